"""The real-data figures (issue 20, `figures/real.py`) from the pipeline's tables: every
panel says real data, axes carry units, and the notebook only calls them."""

import pandas as pd
import pytest

from thesis_lib import paths, trace, world
from thesis_lib.figures import real as F
from thesis_lib.mapping.mapfile import load_map
from thesis_lib.sonar.model import load_model

REAL = paths.ROOT / "data" / "derived" / "real" / "imperial-nxt"
ROOM = paths.ROOT / "data" / "raw" / "real" / "imperial-nxt"


@pytest.fixture(scope="module")
def tables():
    return {n: pd.read_csv(REAL / f"{n}.csv") for n in ("loo", "maps", "sensitivity", "readings")}


def _titles(fig):
    return [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes if ax.get_visible()]


def test_scans_figure_one_panel_per_scan_in_metres():
    placed = trace.read_trace(REAL / "placed.jsonl").scans
    env = world.load_environment(ROOM / "imperial-nxt.json")
    fig, axes = F.scans_figure(placed, env)
    assert len(axes) == len(placed) == 5
    assert "real data" in fig.get_suptitle()
    assert axes[0].get_ylabel() == "y (m)" and all(a.get_xlabel() == "x (m)" for a in axes)
    assert axes[0].get_legend() is not None


def test_model_figure_compares_both_models_on_held_out_scans(tables):
    fig, (ax, bx) = F.model_figure(tables["readings"], tables["loo"],
                                   load_model(REAL / "sensor_model.json"))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("Polaroid" in t for t in labels) and any("learned" in t for t in labels)
    assert any("real data" in t for t in labels)
    assert len(bx.patches) == 4 * len(tables["loo"])  # four bars per held-out scan
    assert "(nats)" in bx.get_ylabel() and "(deg)" in ax.get_xlabel()


def test_maps_and_sensitivity_figures_say_real_data(tables):
    env = world.load_environment(ROOM / "imperial-nxt.json")
    maps = {tuple(f.stem.split("--")): load_map(f) for f in sorted((REAL / "maps").glob("*.json"))}
    fig, axes = F.maps_figure(maps, env, tables["maps"])
    assert sum(a.get_visible() for a in axes.flat) == len(maps)
    assert "real data" in fig.get_suptitle() and fig.legends
    fig, axes = F.sensitivity_figure(tables["sensitivity"])
    assert len(axes) == tables["sensitivity"]["model"].nunique()
    assert all("real data" in t for t in _titles(fig)[1:])
    assert axes[0].get_legend() is not None
