"""Run a chapter notebook with papermill and write its executed copy and HTML to ``reports/``.

The executed notebook is written without timing noise (papermill's per-cell start/end times,
durations and kernel metadata are removed), and the HTML hides inputs, so both are
byte-identical from run to run.

Only the pipeline writes the committed results: opened by hand (JupyterLab, papermill
without parameters), a notebook's output parameters default to :func:`scratch`, a folder
git ignores; ``thesis notebook run NAME`` passes :data:`PIPELINE_OUTPUTS` instead.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from thesis_lib import paths

REPORT_NOTEBOOKS = paths.REPORTS / "notebooks"
SCRATCH_ENV = "THESIS_SCRATCH"  # overrides the scratch folder
SCRATCH = paths.ROOT / "scratch"

# The committed outputs of each chapter notebook, as papermill parameters (repo-relative).
PIPELINE_OUTPUTS = {
    "01_ch8_sensor_model": {"figures_dir": "reports/figures/ch8",
                            "metrics_path": "reports/metrics/ch8.json"},
    "02_ch7_grid_mapping": {"fig_dir": "reports/figures/ch7",
                            "metrics_path": "reports/metrics/ch7.json"},
    "03_ch9_bayesian_mapping": {"fig_dir": "reports/figures/ch9",
                                "metrics_path": "reports/metrics/ch9.json"},
    "04_ch6_hippocampus": {"figures_dir": "reports/figures/ch6",
                           "metrics_path": "reports/metrics/ch6.json"},
    "05_real_data": {"figures": "reports/figures/real", "metrics": "reports/metrics/real.json"},
}


def scratch(*parts: str) -> Path:
    """A folder for a notebook run by hand: ``$THESIS_SCRATCH/PARTS`` or ``scratch/PARTS``.

    The folder is created; the default one holds a ``.gitignore`` of ``*``, so nothing
    written there shows in ``git status``.
    """
    base = Path(os.environ.get(SCRATCH_ENV) or SCRATCH)
    base.mkdir(parents=True, exist_ok=True)
    ignore = base / ".gitignore"
    if base == SCRATCH and not ignore.exists():
        ignore.write_text("# written by thesis_lib.notebooks_run.scratch: never committed\n*\n",
                          encoding="utf-8")
    out = base.joinpath(*parts)
    out.mkdir(parents=True, exist_ok=True)
    return out


def output_path(value, *parts: str) -> Path:
    """A notebook's output parameter: ``value`` (repo-relative or absolute) if given, else
    ``scratch(*parts[:-1]) / parts[-1]`` for a file (``parts`` ending in a suffix) or
    ``scratch(*parts)`` for a folder."""
    if value:
        p = Path(value)
        return p if p.is_absolute() else paths.ROOT / p
    if Path(parts[-1]).suffix:
        return scratch(*parts[:-1]) / parts[-1]
    return scratch(*parts)


def pipeline_parameters(name: str, parameters: dict | None = None) -> dict:
    """The committed output paths of notebook ``name``, overridden by ``parameters``."""
    return {**PIPELINE_OUTPUTS.get(name, {}), **(parameters or {})}


def strip_timing(nb: dict) -> dict:
    """Remove the metadata that changes from run to run (times, durations, versions, the
    random id of papermill's injected-parameters cell)."""
    nb.get("metadata", {}).pop("papermill", None)
    nb.get("metadata", {}).pop("widgets", None)
    # the interpreter's patch version differs between machines; the kernel name says enough
    nb.get("metadata", {}).get("language_info", {}).pop("version", None)
    for cell in nb.get("cells", []):
        md = cell.get("metadata", {})
        if "injected-parameters" in md.get("tags", []):
            cell["id"] = "injected-parameters"  # papermill draws a random id for this cell
        md.pop("execution", None)
        pm = md.get("papermill")
        if isinstance(pm, dict):
            for key in ("start_time", "end_time", "duration", "exception", "status"):
                pm.pop(key, None)
            if not pm:
                md.pop("papermill")
        for out in cell.get("outputs", []):
            out.get("metadata", {}).pop("execution", None)
    return nb


def run_notebook(name: str, parameters: dict | None = None, *, out_dir: Path | None = None,
                 html: bool = True, cwd: Path | None = None) -> Path:
    """Execute ``notebooks/NAME.ipynb`` with ``parameters``; return the executed copy's path.

    Writes ``OUT_DIR/NAME.ipynb`` (timing stripped) and, with ``html``, ``OUT_DIR/NAME.html``
    (inputs hidden). ``OUT_DIR`` defaults to ``reports/notebooks``.
    """
    import papermill as pm

    src = paths.NOTEBOOKS / f"{name}.ipynb"
    out_dir = Path(out_dir) if out_dir is not None else REPORT_NOTEBOOKS
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.ipynb"
    pm.execute_notebook(str(src), str(out), parameters=parameters or {}, kernel_name="python3",
                        progress_bar=False, cwd=str(cwd or paths.ROOT), log_output=False)
    nb = strip_timing(json.loads(out.read_text(encoding="utf-8")))
    out.write_text(json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n",
                   encoding="utf-8")
    if html:
        write_html(out, out_dir / f"{name}.html")
    return out


def write_html(executed: Path, html_path: Path) -> Path:
    """HTML of an executed notebook with inputs hidden."""
    import nbformat
    from nbconvert import HTMLExporter

    nb = nbformat.read(str(executed), as_version=4)
    exporter = HTMLExporter(exclude_input=True, exclude_input_prompt=True,
                            exclude_output_prompt=True)
    body, _ = exporter.from_notebook_node(nb)
    html_path.write_text(body, encoding="utf-8")
    return html_path
