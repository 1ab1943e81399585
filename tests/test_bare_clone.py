"""A clone with nothing beside it: the real data inside the repository, checked by sha256,
and imports that never touch existing outputs when their source is bad."""

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from thesis_lib import cli, paths
from thesis_lib.errors import InputError
from thesis_lib.importers import imperial_nxt

SRC = paths.IMPERIAL_NXT
OUTPUTS = (imperial_nxt.ENV_FILE, imperial_nxt.TRACE_NAME)


def _tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=paths.ROOT, check=True,
                             capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [paths.ROOT / p for p in out.decode().split("\0") if p]


def test_no_tracked_file_refers_to_a_folder_beside_the_repository():
    # built from parts so that this file does not match itself
    needles = [".." + "/shared", "shared" + "/spec", "shared" + "/notes",
               "shared" + "/data", "shared" + "/thesis"]
    bad = []
    for f in _tracked_files():
        if f.suffix in (".png", ".lock") or not f.is_file():
            continue
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        bad += [f"{paths.relative(f)}: {n}" for n in needles if n in text]
    assert not bad, bad


def test_every_external_file_is_listed_with_its_sha256():
    sums = imperial_nxt.read_manifest(SRC)
    files = sorted(p.relative_to(SRC).as_posix() for p in SRC.rglob("*")
                   if p.is_file() and p.name != imperial_nxt.MANIFEST)
    assert sorted(sums) == files
    for name, digest in sums.items():
        assert hashlib.sha256((SRC / name).read_bytes()).hexdigest() == digest, name


@pytest.fixture()
def source(tmp_path):
    """A writable copy of the real data, and a folder already holding good outputs."""
    src = tmp_path / "src"
    shutil.copytree(SRC, src)
    os.chmod(src / "scans-360", 0o755)
    for p in src.rglob("*"):
        os.chmod(p, 0o755 if p.is_dir() else 0o644)
    out = tmp_path / "out"
    imperial_nxt.convert(src, out)
    before = {n: (out / n).read_bytes() for n in OUTPUTS}
    return src, out, before


def _unlisted(src: Path, name: str) -> None:
    """Drop ``name`` from the manifest (a user's edited recording has no valid sum)."""
    m = src / imperial_nxt.MANIFEST
    m.write_text("".join(ln + "\n" for ln in m.read_text().splitlines()
                         if not ln.endswith("  " + name)))


BAD_SCANS = {
    "empty": b"",
    "binary": bytes(range(256)) * 4,
    "nan": b"30\n" * 100 + b"nan\n" + b"30\n" * 259,
    "infinity": b"30\n" * 5 + b"Infinity\n" + b"30\n" * 354,
    "negative": b"30\n" * 7 + b"-4\n" + b"30\n" * 352,
    "impossible": b"30\n" * 9 + b"1000\n" + b"30\n" * 350,
    "decimal": b"30\n" * 2 + b"30.5\n" + b"30\n" * 357,
    "short": b"30\n" * 359,
    "huge": b"30\n" * 200_000,
}


@pytest.mark.parametrize("kind", sorted(BAD_SCANS))
def test_a_bad_scan_file_leaves_existing_outputs_untouched(source, kind, capsys):
    src, out, before = source
    name = "scans-360/loc_02.dat"
    (src / name).write_bytes(BAD_SCANS[kind])
    _unlisted(src, name)
    code = cli.main(["import", "imperial-nxt", str(src), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "loc_02.dat" in err, err
    assert "codec" not in err and "Traceback" not in err
    assert {n: (out / n).read_bytes() for n in OUTPUTS} == before
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)  # no temporaries left


@pytest.mark.parametrize("text", ['{"units": "cm", "walls": [[0, 0, NaN, 10]], '
                                  '"scan_positions": [[1, 1]]}',
                                  '{"units": "cm", "walls": [[0, 0, Infinity, 10]], '
                                  '"scan_positions": [[1, 1]]}',
                                  '{"units": "cm", "walls": [[0, 0, 0, 0]], '
                                  '"scan_positions": [[1, 1]]}'])
def test_non_finite_or_degenerate_arena_is_refused(source, text, capsys):
    src, out, before = source
    (src / "arena.json").write_text(text)
    _unlisted(src, "arena.json")
    assert cli.main(["import", "imperial-nxt", str(src), "--out", str(out)]) == 2
    assert "arena.json" in capsys.readouterr().err
    assert {n: (out / n).read_bytes() for n in OUTPUTS} == before


def test_a_changed_source_file_fails_its_checksum(source):
    src, out, before = source
    f = src / "scans-360" / "loc_01.dat"
    lines = f.read_text().splitlines()
    lines[0] = str(int(lines[0]) % 200 + 1)  # one reading changed, still a valid value
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"loc_01.dat: sha256 .* differs"):
        imperial_nxt.convert(src, out)
    assert {n: (out / n).read_bytes() for n in OUTPUTS} == before


def test_an_unwritable_output_is_found_before_reading(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="is a file, not a folder"):
        imperial_nxt.convert(SRC, blocker / "out")


def test_import_stage_keeps_its_committed_outputs_when_the_source_is_bad(tmp_path):
    """The real ``import_real`` stage of dvc.yaml, run by DVC in a scratch repository whose
    source has one bad file: DVC must not delete the outputs before the command fails."""
    dvc = Path(sys.executable).with_name("dvc")
    thesis = Path(sys.executable).with_name("thesis")
    if not (dvc.exists() and thesis.exists()):
        pytest.skip("dvc or thesis not installed beside this interpreter")
    stage = yaml.safe_load((paths.ROOT / "dvc.yaml").read_text())["stages"]["import_real"]
    repo = tmp_path / "repo"
    (repo / "data" / "raw" / "real").mkdir(parents=True)
    shutil.copytree(SRC, repo / "data" / "external" / "imperial-nxt")
    out = repo / "data" / "raw" / "real" / "imperial-nxt"
    shutil.copytree(paths.REAL / "imperial-nxt", out)
    before = {n: (out / n).read_bytes() for n in OUTPUTS}
    deps = [d for d in stage["deps"] if not d.startswith("thesis_lib")]
    (repo / "dvc.yaml").write_text(yaml.safe_dump(
        {"stages": {"import_real": {"cmd": stage["cmd"], "deps": deps,
                                    "outs": stage["outs"]}}}))
    env = {**os.environ, "PATH": f"{thesis.parent}{os.pathsep}{os.environ['PATH']}"}
    run = {"cwd": repo, "env": env, "capture_output": True, "text": True}
    subprocess.run(["git", "init", "-q"], check=True, **run)
    subprocess.run([str(dvc), "init", "-q"], check=True, **run)
    bad = repo / "data" / "external" / "imperial-nxt" / "scans-360" / "loc_03.dat"
    os.chmod(bad, 0o644)
    bad.write_bytes(b"\x00\xff" * 100)
    res = subprocess.run([str(dvc), "repro", "import_real"], **run)
    assert res.returncode != 0
    assert "loc_03.dat" in res.stdout + res.stderr
    assert {n: (out / n).read_bytes() for n in OUTPUTS} == before
    shutil.rmtree(repo / "data" / "external")  # a missing source: the same
    res = subprocess.run([str(dvc), "repro", "import_real"], **run)
    assert res.returncode != 0
    assert {n: (out / n).read_bytes() for n in OUTPUTS} == before
