"""Run a chapter notebook with papermill and write its executed copy and HTML to ``reports/``.

The executed notebook is written without timing noise (papermill's per-cell start/end times,
durations and kernel metadata are removed), and the HTML hides inputs, so both are
byte-identical from run to run.
"""

from __future__ import annotations

import json
from pathlib import Path

from thesis_lib import paths

REPORT_NOTEBOOKS = paths.REPORTS / "notebooks"


def strip_timing(nb: dict) -> dict:
    """Remove the metadata that changes from run to run (times, durations, versions)."""
    nb.get("metadata", {}).pop("papermill", None)
    nb.get("metadata", {}).pop("widgets", None)
    # the interpreter's patch version differs between machines; the kernel name says enough
    nb.get("metadata", {}).get("language_info", {}).pop("version", None)
    for cell in nb.get("cells", []):
        md = cell.get("metadata", {})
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
