"""The fuzzy gain's worth under contract v2, measured: AFDSC against the same law with c3 fixed, at equal
chattering, on paper-b50, load-step, slip and a mass × floor-friction grid; seeds 0-9, 20 s.

Pairs (each AFDSC against its DSC):
- ``default``: ``afdsc.Controller()`` against the same controller with its fuzzy system off and c3 at the fuzzy
  system's surface value, 45 (same gains, same estimator: the fuzzy schedule is the only difference);
- ``tuned @ B``: AFDSC and DSC each tuned under the chattering bound B by ``benchmarks/pareto.py`` (the same
  procedure and budget; DSC's c3 is the best fixed value the tuner found), for the bounds stored there.

A difference counts as more than the seed spread when the two interquartile ranges over the seeds do not
overlap; the paired seeds (the same noise for both) are also counted (seeds where AFDSC is lower).

    python benchmarks/fuzzy_worth.py            # after benchmarks/pareto.py; writes docs/contract-v2.md's table
"""

from __future__ import annotations

import argparse
import json
import sys

import _v2
import numpy as np
from _common import ROOT, provenance, replace_marked

from afdsc.control.presets import gains_for

SCENARIOS = ("paper-b50", "load-step", "slip")
GRID = {"mass": (10.0, 30.0, 50.0), "mu": (0.3, 0.5, 0.8)}
PARETO = ROOT / "benchmarks" / "results" / "pareto"
OUT = ROOT / "benchmarks" / "results" / "fuzzy-worth.json"
DOC = ROOT / "docs" / "contract-v2.md"
BEGIN, END = "<!-- fuzzy-worth: written by benchmarks/fuzzy_worth.py -->", "<!-- /fuzzy-worth -->"


def pairs(bounds):
    out = [("default", gains_for("afdsc", "default"), gains_for("dsc", "default"))]
    for bound in bounds:
        path = PARETO / f"tuned-{bound:g}.json"
        if not path.exists():
            continue
        tuned = json.loads(path.read_text())["variants"]["tuned-v2"]
        if "afdsc" in tuned and "dsc" in tuned:
            out.append((f"tuned @ {bound:g}", tuned["afdsc"]["gains"], tuned["dsc"]["gains"]))
    return out


def position(rows):
    return np.maximum(_v2.column(rows, "max_error_x"), _v2.column(rows, "max_error_y"))


def compare(a, b) -> dict:
    """Median, IQR and paired wins of AFDSC's (a) and DSC's (b) values over the same seeds."""
    qa, qb = np.percentile(a, [25, 75]), np.percentile(b, [25, 75])
    return {
        "afdsc": float(np.median(a)),
        "dsc": float(np.median(b)),
        "afdsc_iqr": [float(q) for q in qa],
        "dsc_iqr": [float(q) for q in qb],
        "afdsc_lower_seeds": int(np.sum(a < b)),
        "seeds": int(len(a)),
        "beyond_spread": bool(qa[1] < qb[0] or qb[1] < qa[0]),
    }


def measure(bounds) -> dict:
    doc = {"provenance": provenance(), "pairs": {}}
    points = tuple((("mass", m), ("mu", u)) for m in GRID["mass"] for u in GRID["mu"])
    for label, afdsc, dsc in pairs(bounds):
        entry = doc["pairs"].setdefault(label, {})
        for scenario in SCENARIOS + ("mass-mu",):
            if scenario == "mass-mu":
                ra, rb = (
                    _v2.run("afdsc", afdsc, "paper-a", points=points),
                    _v2.run("dsc", dsc, "paper-a", points=points),
                )
            else:
                ra, rb = _v2.run("afdsc", afdsc, scenario), _v2.run("dsc", dsc, scenario)
            entry[scenario] = {
                "position": compare(position(ra), position(rb)),
                "heading": compare(_v2.column(ra, "max_error_theta"), _v2.column(rb, "max_error_theta")),
                "chattering": compare(_v2.column(ra, "chattering"), _v2.column(rb, "chattering")),
            }
            print(label, scenario, json.dumps(entry[scenario]["position"]), flush=True)
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def cell(c: dict, scale: float, digits: int = 2) -> str:
    mark = " ✱" if c["beyond_spread"] else ""
    return (
        f"{c['afdsc'] * scale:.{digits}f} vs {c['dsc'] * scale:.{digits}f} "
        f"({c['afdsc_lower_seeds']}/{c['seeds']}){mark}"
    )


def markdown(doc: dict) -> str:
    lines = [
        f"Contract v2, seeds 0-9, 20 s; {doc['provenance']}. Regenerate: `python benchmarks/fuzzy_worth.py` "
        "(after `python benchmarks/pareto.py`). Each cell: AFDSC vs DSC medians (runs where AFDSC is lower / "
        "runs); ✱ = the interquartile ranges over the runs do not overlap (a difference beyond the seed spread). "
        f"mass-mu: paper-a on masses {', '.join(f'{m:g}' for m in GRID['mass'])} kg × floors μ "
        f"{', '.join(f'{u:g}' for u in GRID['mu'])}, 9 points × 10 seeds pooled.",
        "",
        "| pair | scenario | max position error mm | max heading error mrad | chattering N·m |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, entry in doc["pairs"].items():
        for scenario, c in entry.items():
            lines.append(
                f"| {label} | {scenario} | {cell(c['position'], 1e3)} | {cell(c['heading'], 1e3)} | "
                f"{cell(c['chattering'], 1, 3)} |"
            )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.1,0.3,1", help="the tuned pairs' chattering bounds (N·m)")
    args = parser.parse_args(argv)
    doc = measure([float(b) for b in args.bounds.split(",")])
    text = markdown(doc)
    print(text)
    if DOC.exists():
        replace_marked(DOC, BEGIN, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
