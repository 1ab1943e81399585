"""One dispatch to the mapping methods (issue 23): :mod:`thesis_lib.mapping.registry` builds
every method for the command line, the experiments and the real data, and its mappers fed
scan by scan give the maps the methods' own ``build_map`` gives."""

from __future__ import annotations

import inspect

import pytest

from thesis_lib import paths, trace
from thesis_lib.mapping import METHODS, registry
from thesis_lib.robot.runs import simulate_run
from thesis_lib.world import load_environment


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """Ten scans of a simulated run in the figure 7.4 room."""
    path = tmp_path_factory.mktemp("registry") / "run.jsonl"
    simulate_run(load_environment("mixed"), 1, 10, 3, path)
    return trace.read_trace(path).scans


@pytest.mark.parametrize("method", METHODS)
def test_the_registry_builds_what_the_methods_module_builds(method, scans):
    mod = registry.module(method)
    kwargs = {"method": method} if mod.__name__.endswith("certainty") else {}
    assert registry.build_map(method, scans).to_json() == \
        mod.build_map(scans, **kwargs).to_json()
    assert registry.build_map(method, scans).method == method


@pytest.mark.parametrize("method", [m for m in METHODS if m != "bayes"])
def test_a_mapper_fed_scan_by_scan_gives_build_map_of_the_scans_so_far(method, scans):
    poses = [s.best_pose for s in scans]
    mapper = registry.incremental(method, poses)
    for n, sc in enumerate(scans, start=1):
        mapper.add_scan(sc.best_pose, sc.angles, sc.ranges)
        if n in (1, 4, 10):
            assert mapper.to_map().to_json() == registry.build_map(method, scans[:n]).to_json()


def test_bayes_is_rebuilt_and_unknown_methods_are_refused():
    assert registry.incremental("bayes") is None
    with pytest.raises(ValueError, match="unknown mapping method 'nonsense'"):
        registry.build_map("nonsense", [])
    with pytest.raises(ValueError, match="needs the run's poses"):
        registry.incremental("limcho")


def test_no_module_but_the_registry_dispatches_to_the_mappers():
    """The command line, chapter 7 and the real data go through the registry: no other
    library module imports a mapping module by name."""
    pkg = paths.ROOT / "thesis_lib"
    here = inspect.getsourcefile(registry)
    others = [p for p in pkg.rglob("*.py") if str(p) != here
              and 'import_module(f"thesis_lib.mapping.' in p.read_text()]
    assert others == []
