"""The claims scorecard: claims as data, reports/README.md and index.html, the README block."""

import json

import pytest

from thesis_lib import report
from thesis_lib.claims import Claim, verdict, write_claims


def claim(i, v="holds", headline=False):
    return Claim(id=f"ch9.c{i}", statement=f"claim {i}", section="9.5.2, figure 9.13",
                 thesis_value="higher", our_value="0.8 vs 0.6", statistic="paired t, p=0.01",
                 verdict=v, headline=headline)


def test_write_claims_writes_every_field(tmp_path):
    out = write_claims("ch9", [claim(1), claim(2, "fails")], path=tmp_path / "ch9.json")
    obj = json.loads(out.read_text())
    assert obj["chapter"] == "ch9" and len(obj["claims"]) == 2
    assert set(obj["claims"][0]) >= {"id", "statement", "section", "thesis_value",
                                     "our_value", "statistic", "verdict", "simulated"}


def test_claims_reject_bad_verdicts_and_duplicate_ids(tmp_path):
    with pytest.raises(ValueError):
        claim(1, "maybe")
    with pytest.raises(ValueError):
        write_claims("ch9", [claim(1), claim(1)], path=tmp_path / "x.json")
    assert verdict(True) == "holds" and verdict(False) == "fails"
    assert verdict(None) == "not tested"


def test_build_report_lists_claims_figures_and_notebooks(tmp_path):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "figures" / "ch9").mkdir(parents=True)
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "figures" / "ch9" / "fig9_13.png").write_bytes(b"\x89PNG")
    (tmp_path / "notebooks" / "03_ch9.html").write_text("<html></html>")
    write_claims("ch9", [claim(1), claim(2, "fails")], path=tmp_path / "metrics" / "ch9.json")
    write_claims("ch8", [claim(3)], path=tmp_path / "metrics" / "ch8.json")
    s = report.build(tmp_path, headline=["figures/ch9/fig9_13.png"])
    assert s["claims"] == 3 and s["holds"] == 2 and s["fails"] == 1
    md = (tmp_path / "README.md").read_text()
    assert md.index("Chapter 8") < md.index("Chapter 9")  # the thesis's reading order
    assert "claim 2" in md and "notebooks/03_ch9.html" in md
    assert "![fig9_13](figures/ch9/fig9_13.png)" in md
    assert "claim 1" in (tmp_path / "index.html").read_text()
    first = (tmp_path / "README.md").read_bytes()
    report.build(tmp_path, headline=["figures/ch9/fig9_13.png"])
    assert (tmp_path / "README.md").read_bytes() == first


def test_readme_block_shows_headline_claims(tmp_path):
    (tmp_path / "m").mkdir()
    write_claims("ch9", [claim(1), claim(2, headline=True), claim(3)],
                 path=tmp_path / "m" / "ch9.json")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{report.README_START}\nold\n{report.README_END}\nrest\n")
    assert report.update_readme(readme, tmp_path / "m")
    text = readme.read_text()
    assert "claim 2" in text and "claim 1" not in text and "\nold\n" not in text
    assert text.endswith("rest\n")
    assert not report.update_readme(readme, tmp_path / "m")  # idempotent


def test_executed_notebooks_lose_their_timing_and_version_noise():
    from thesis_lib.notebooks_run import strip_timing

    nb = {"metadata": {"papermill": {"duration": 3.2}, "language_info": {"name": "python",
                                                                         "version": "3.11.7"}},
          "cells": [{"id": "a1b2c3d4", "metadata": {"tags": ["injected-parameters"]}},
                    {"metadata": {"execution": {"iopub.status.busy": "2026"},
                                  "papermill": {"start_time": "x", "end_time": "y",
                                                "duration": 1.0, "status": "completed"}},
                     "outputs": [{"metadata": {"execution": 1}}]}]}
    out = strip_timing(nb)
    assert "papermill" not in out["metadata"]
    assert out["metadata"]["language_info"] == {"name": "python"}
    assert out["cells"][0]["id"] == "injected-parameters"  # not papermill's random one
    assert out["cells"][1]["metadata"] == {} and out["cells"][1]["outputs"][0]["metadata"] == {}


def test_index_is_a_front_page_with_a_linked_thumbnail_per_figure(tmp_path):
    (tmp_path / "metrics").mkdir()
    for d in ("ch9", "environments"):
        (tmp_path / "figures" / d).mkdir(parents=True)
    (tmp_path / "figures" / "ch9" / "fig9_13.png").write_bytes(b"\x89PNG")
    (tmp_path / "figures" / "environments" / "walls.png").write_bytes(b"\x89PNG")
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "notebooks" / "03_ch9_bayesian_mapping.html").write_text("<html></html>")
    write_claims("ch9", [claim(1)], path=tmp_path / "metrics" / "ch9.json")
    report.build(tmp_path)
    page = (tmp_path / "index.html").read_text()
    for fig in ("figures/ch9/fig9_13.png", "figures/environments/walls.png"):
        assert f"<a href='{fig}'><img src='{fig}'" in page
    # the chapter's gallery sits under its title, with its notebook's link
    ch9 = page.index("<h3>Chapter 9")
    assert ch9 < page.index("figures/ch9/fig9_13.png", ch9)
    assert "href='notebooks/03_ch9_bayesian_mapping.html'" in page[ch9:]
    assert page.index("claim 1") < ch9  # the scorecard first


def test_dvc_files_are_mean_curves_and_a_few_headline_numbers(tmp_path):
    import csv

    derived = tmp_path / "derived"
    (derived / "ch9").mkdir(parents=True)
    rows = ["room,run,method,scans,quality"]
    for run, q in (("run-00", 0.2), ("run-01", 0.4)):
        for k in (1, 2):
            rows += [f"empty,{run},bayes,{k},{q * k}", f"empty,{run},leerecce,{k},{q / 2}"]
    (derived / "ch9" / "quality.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "metrics").mkdir()
    write_claims("ch9", [claim(1), claim(2, "fails"), claim(3, "partly")],
                 path=tmp_path / "metrics" / "ch9.json")
    written = report.write_dvc_files(tmp_path, derived)
    assert written == {"curves": ["curves/ch9_quality_vs_scans.csv"],
                       "headline": ["headline/ch9.json"]}
    with open(tmp_path / "curves" / "ch9_quality_vs_scans.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["scans"] for r in table] == ["1", "2"]
    assert float(table[1]["empty_bayes"]) == pytest.approx(0.6)  # mean of 0.4 and 0.8
    assert float(table[0]["empty_leerecce"]) == pytest.approx(0.15)
    head = json.loads((tmp_path / "headline" / "ch9.json").read_text())
    assert head == {"claims": 3, "holds": 1, "fails": 1, "partly": 1,
                    "quality_bayes": pytest.approx(0.6), "quality_leerecce": 0.15}
    first = (tmp_path / "curves" / "ch9_quality_vs_scans.csv").read_bytes()
    report.write_dvc_files(tmp_path, derived)
    assert (tmp_path / "curves" / "ch9_quality_vs_scans.csv").read_bytes() == first
