"""How much the results depend on the world (issue 18): every claim of chapters 7 and 9 that
comes from simulated runs, judged twice, from the same rooms, start poses and seeds.

- **physical**: the default world (echoes computed from acoustics, ``thesis_lib.sonar.physics``),
  mapped with the sensor model ``thesis fit-sensor`` fitted to the physical calibration;
- **model**: echoes drawn from chapter 8's models with the thesis's published values, mapped
  with the model fitted to that world's calibration: the mapper's likelihood is then, up to
  the fit, the world's own.

The chapter 9 examples computed from the model alone (figures 9.2, 9.10, 9.15) and the
exploration-strategy sweep (run in the physical world only: it would double the longest
stage) are not part of the comparison. Simulated data, both columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from thesis_lib import paths
from thesis_lib.claims import Claim
from thesis_lib.errors import InputError
from thesis_lib.jsonio import write_json

WORLD_NAMES = ("physical", "model")


@dataclass(frozen=True)
class WorldOutputs:
    """One world's experiment folders (relative to the repository root, or absolute)."""

    ch7: str  # `thesis ch7 compare` output
    ch9: str  # `thesis ch9 grid` output
    ch9_localise: str  # `thesis ch9 localise` output


PIPELINE = {
    "physical": WorldOutputs("data/derived/ch7", "data/derived/ch9",
                             "data/derived/ch9_localise"),
    "model": WorldOutputs("data/derived/model-world/ch7", "data/derived/model-world/ch9",
                          "data/derived/model-world/ch9_localise"),
}


def _dir(p: str | Path) -> Path:
    p = Path(p)
    p = p if p.is_absolute() else paths.ROOT / p
    if not p.is_dir():
        raise InputError("no such folder (run its pipeline stage first)", path=p)
    return p


def world_claims(out: WorldOutputs, world: str = "physical") -> list[Claim]:
    """The chapter 7 and chapter 9 claims judged on one world's outputs (the same functions
    the chapter notebooks use)."""
    from thesis_lib.experiments import ch7, ch9, ch9_localise

    res = ch7.load_results(_dir(out.ch7))
    d9 = _dir(out.ch9)
    quality, decimation = ch9.load_tables(d9)
    c9, _ = ch9.claims(quality, decimation, spurious=ch9.load_spurious(d9),
                       cans=ch9.load_cans(d9))
    loc = ch9_localise.load_table(_dir(out.ch9_localise))
    lp = ch9_localise.LocaliseExperimentParams(rooms=tuple(dict.fromkeys(loc["room"])))
    return list(ch7.claims(res)) + list(c9) + list(ch9_localise.claims(loc, lp, world))


def compare(outputs: dict[str, WorldOutputs] | None = None) -> pd.DataFrame:
    """One row per claim: its verdict and our value in each world, and whether the
    verdict is the same."""
    outputs = outputs or PIPELINE
    judged = {w: {c.id: c for c in world_claims(outputs[w], w)} for w in WORLD_NAMES}
    ids = list(judged["physical"])
    ids += [i for i in judged["model"] if i not in judged["physical"]]
    rows = []
    for cid in ids:
        p, m = judged["physical"].get(cid), judged["model"].get(cid)
        ref = p or m
        rows.append({"claim": cid, "chapter": cid.split(".")[0], "section": ref.section,
                     "statement": ref.statement,
                     "physical": p.verdict if p else "not tested",
                     "model": m.verdict if m else "not tested",
                     "same": bool(p and m and p.verdict == m.verdict),
                     "physical_value": p.our_value if p else "",
                     "model_value": m.our_value if m else ""})
    return pd.DataFrame(rows)


def write(df: pd.DataFrame, out_dir: str | Path, outputs: dict[str, WorldOutputs] | None = None
          ) -> dict:
    """``verdicts.csv`` and ``summary.json`` in ``out_dir``; returns the summary."""
    outputs = outputs or PIPELINE
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "verdicts.csv", index=False, lineterminator="\n")
    summary = {
        "experiment": "world comparison (issue 18)",
        "simulated": True,
        "claims": len(df),
        "same": int(df["same"].sum()),
        "changed": [r.claim for r in df.itertuples() if not r.same],
        "holds": {w: int((df[w] == "holds").sum()) for w in WORLD_NAMES},
        "outputs": {w: vars(outputs[w]) for w in WORLD_NAMES},
    }
    write_json(out / "summary.json", summary)
    return summary


def load(out_dir: str | Path) -> pd.DataFrame:
    """The table :func:`write` wrote."""
    path = Path(out_dir) / "verdicts.csv"
    if not path.exists():
        raise InputError("no world comparison here (run `thesis worlds`)", path=path)
    return pd.read_csv(path, keep_default_na=False)


def markdown(df: pd.DataFrame) -> str:
    """The report's table: claim, verdict in each world, and the two values."""
    def cell(t) -> str:
        return str(t).replace("|", "\\|").replace("\n", " ")

    lines = ["| claim | physical world | model world | physical: ours | model: ours |",
             "|---|---|---|---|---|"]
    for r in df.itertuples():
        mark = "" if r.same else " **(changed)**"
        lines.append(f"| `{r.claim}`{mark} | {r.physical} | {r.model} | "
                     f"{cell(r.physical_value)} | {cell(r.model_value)} |")
    return "\n".join(lines) + "\n"
