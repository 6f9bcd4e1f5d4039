"""Every controller tuned under a sweep of chattering bounds, one procedure and one budget, then each bound's best
gains judged on the evaluation seeds; per scenario, the Pareto front of the worst Table 2 ratio against
chattering, all four controllers on one figure. Contract v2 by default, ``--contract v3`` the same under v3.

Run from the repository root (after ``maturin develop --release``):

    python benchmarks/pareto.py                      # tunes what is missing, evaluates, draws, writes the docs
    python benchmarks/pareto.py --retune             # tunes everything again (after a controller change)
    python benchmarks/pareto.py --bounds 0.3 --kinds afdsc,dsc   # a part of it
    python benchmarks/pareto.py --contract v3        # under contract v3 (bounds 0.05-0.3 by default)

Tuning (``afdsc.campaigns.tuning``, the same as ``afdsc tune --contract C --max-chattering B``): variant
``tuned-v2`` (``tuned-v3``), scenarios paper-a and paper-b50, seeds 100-105 (the slip bound on the worst of them), 10 s runs, the ``lhs-local`` sampler seeded 0
(the start point, a Latin hypercube over half the budget, then Gaussian steps around the best), rounds of 4
trials on a LocalCluster, the same budget for every controller (default 80 trials). Not TPE: measured with it
(same budget), AFDSC's and DSC's best at every bound from 0.05 to 1 N·m was their start point, trial 0, while
the local steps improve on it (at 0.2 N·m: J 2.35 → 2.00). Each bound's result goes
to ``benchmarks/results/pareto/tuned-B.json`` (under v3 ``benchmarks/results/pareto-v3/``); the run at the
contract's own bound (v2 0.3, v3 0.1 N·m) is also the stored set, ``python/afdsc/control/tuned_gains_v2.json``
(``tuned_gains_v3.json``). Evaluation: seeds 0-9, 20 s, under the contract, through the campaign batch loop;
``evaluation.json`` beside the tuning results. Figures: ``docs/figures/contract-v2/pareto-SCENARIO.png``
(``contract-v3``); the table goes into docs/contract-v2.md (docs/controller-v3.md) between its markers.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import _v2
from _common import ROOT, provenance, replace_marked

from afdsc.campaigns.cluster import ClusterOptions, close_client, dask_client
from afdsc.campaigns.tuning import TuneConfig, tune, write_result
from afdsc.contract import max_chattering
from afdsc.control.presets import TUNED_GAINS_V2_PATH, TUNED_GAINS_V3_PATH, gains_for

KINDS = ("afdsc", "dsc", "smc", "kanayama")
SCENARIOS = ("paper-a", "paper-b50")
COLOURS = {"afdsc": "tab:blue", "dsc": "tab:orange", "smc": "tab:green", "kanayama": "tab:red"}


@dataclass(frozen=True)
class Study:
    """Where one contract's study reads and writes, and what it compares with."""

    contract: str
    bounds: tuple
    stored_path: str  # where the run at the contract's own bound is stored as its tuned set
    out: Path
    doc: Path
    baseline: str  # the shipped set the figure marks
    baseline_label: str
    meets_text: str

    @property
    def bound(self) -> float:
        """The contract's own chattering bound: its run is the stored tuned set."""
        return max_chattering(self.contract)

    @property
    def figures(self) -> Path:
        return ROOT / "docs" / "figures" / f"contract-{self.contract}"


STUDIES = {
    "v2": Study(
        contract="v2",
        bounds=(0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0),
        stored_path=TUNED_GAINS_V2_PATH,
        out=ROOT / "benchmarks" / "results" / "pareto",
        doc=ROOT / "docs" / "contract-v2.md",
        baseline="default",
        baseline_label="afdsc.Controller()",
        meets_text="ratios, slip ≤ 1 %, chattering ≤ 0.3",
    ),
    "v3": Study(
        contract="v3",
        bounds=(0.05, 0.1, 0.2, 0.3),
        stored_path=TUNED_GAINS_V3_PATH,
        out=ROOT / "benchmarks" / "results" / "pareto-v3",
        doc=ROOT / "docs" / "controller-v3.md",
        baseline="v3",
        baseline_label="preset v3",
        meets_text="ratios, slip ≤ 1 %, start slip ≤ 5 %, chattering ≤ 0.1, peak command within the grip",
    ),
}
BEGIN, END = "<!-- pareto-table: written by benchmarks/pareto.py -->", "<!-- /pareto-table -->"
STUDY = STUDIES["v2"]


def variant() -> str:
    return f"tuned-{STUDY.contract}"


def tuned_path(bound: float) -> Path:
    return STUDY.out / f"tuned-{bound:g}.json"


def stored(bound: float, kind: str):
    path = tuned_path(bound)
    if not path.exists():
        return None
    return json.loads(path.read_text()).get("variants", {}).get(variant(), {}).get(kind)


def tune_missing(bounds, kinds, budget: int, retune: bool, workers: int, sampler: str) -> None:
    todo = [(b, k) for b in bounds for k in kinds if retune or stored(b, k) is None]
    if not todo:
        return
    client = dask_client(ClusterOptions(workers=workers))
    try:
        for bound, kind in todo:
            config = TuneConfig(
                controller=kind,
                scenarios=SCENARIOS,
                budget=budget,
                variant=variant(),
                contract=STUDY.contract,
                max_chattering=bound,
                sampler=sampler,
            )
            began = time.perf_counter()
            entry = tune(config, client, log=lambda s: None)
            entry["wall_time_s"] = round(time.perf_counter() - began, 1)
            path = tuned_path(bound)
            if retune and path.exists() and stored(bound, kind) is not None:
                doc = json.loads(path.read_text())
                del doc["variants"][variant()][kind]
                path.write_text(json.dumps(doc, indent=2) + "\n")
            write_result(os.path.relpath(path, ROOT), config, entry)
            print(
                f"bound {bound:g}: {kind} J = {entry['objective']:.4f} (trial {entry['best_trial']}), "
                f"{entry['wall_time_s']:.0f} s",
                flush=True,
            )
    finally:
        close_client(client)


def evaluate(bounds, kinds) -> dict:
    """Each bound's best gains (and the shipped set) on seeds 0-9, 20 s, under the study's contract."""
    path = STUDY.out / "evaluation.json"
    doc = json.loads(path.read_text()) if path.exists() else {}
    entries = [(f"{b:g}", k, stored(b, k)) for b in bounds for k in kinds]
    entries += [("default", k, {"gains": gains_for(k, STUDY.baseline)}) for k in ("afdsc", "dsc")]
    contract = STUDY.contract
    for bound, kind, entry in entries:
        if entry is None:
            continue
        for scenario in SCENARIOS:
            rows = _v2.run(kind, entry["gains"], scenario, contract=contract)
            med = _v2.medians(rows)
            doc.setdefault(bound, {}).setdefault(kind, {})[scenario] = {
                "median": med,
                "worst_ratio": _v2.worst_ratio(med, scenario, contract=contract),
                "meets": _v2.meets(med, scenario, contract),
                "gains": entry["gains"],
            }
    doc["provenance"] = provenance()
    STUDY.out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def front(points):
    """The non-dominated points (lower chattering and lower ratio both better), by chattering."""
    out, best = [], float("inf")
    for x, y in sorted(points):
        if y < best:
            out.append((x, y))
            best = y
    return out


def draw(doc: dict) -> list:
    from afdsc.common.figures import pyplot

    plt = pyplot()
    STUDY.figures.mkdir(parents=True, exist_ok=True)
    written = []
    bounds = sorted(float(b) for b in doc if b not in ("default", "provenance"))
    for scenario in SCENARIOS:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for kind in KINDS:
            pts = [
                (doc[f"{b:g}"][kind][scenario]["median"]["chattering"], doc[f"{b:g}"][kind][scenario]["worst_ratio"])
                for b in bounds
                if kind in doc.get(f"{b:g}", {})
            ]
            if not pts:
                continue
            xs, ys = zip(*pts)
            ax.plot(xs, ys, "o", color=COLOURS[kind], alpha=0.35, markersize=5)
            fx, fy = zip(*front(pts))
            ax.step(fx, fy, where="post", color=COLOURS[kind], label=kind, linewidth=1.8)
            ax.plot(fx, fy, "o", color=COLOURS[kind], markersize=5)
        default = doc.get("default", {}).get("afdsc", {}).get(scenario)
        if default:
            ax.plot(default["median"]["chattering"], default["worst_ratio"], "*", color="k", markersize=13)
            ax.annotate(
                STUDY.baseline_label,
                (default["median"]["chattering"], default["worst_ratio"]),
                xytext=(6, 6),
                textcoords="offset points",
                fontsize=8,
            )
        ax.axhline(1.0, color="0.4", linestyle="--", linewidth=1)
        ax.axvline(STUDY.bound, color="0.4", linestyle=":", linewidth=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median chattering, mean |Δτ| of the command per 1 ms period (N·m)")
        ax.set_ylabel("worst Table 2 ratio (max errors, settling; ≤ 1 meets)")
        ax.set_title(
            f"contract {STUDY.contract} · {scenario} · seeds 0-9 · each controller tuned per bound", fontsize=9
        )
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.2)
        path = STUDY.figures / f"pareto-{scenario}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def markdown(doc: dict, budget: int) -> str:
    bounds = sorted(float(b) for b in doc if b not in ("default", "provenance"))
    lines = [
        f"Contract {STUDY.contract}, evaluation seeds 0-9 (medians), 20 s; tuned on seeds 100-105 with budget "
        f"{budget} per controller and bound (sampler lhs-local); {doc['provenance']}. Regenerate: "
        f"`python benchmarks/pareto.py{'' if STUDY.contract == 'v2' else ' --contract ' + STUDY.contract}`.",
        f"Each cell: worst Table 2 ratio ({STUDY.contract} bounds; ≤ 1 meets) / median chattering N·m; **bold** "
        f"meets Table 2 under {STUDY.contract} ({STUDY.meets_text}).",
        "",
        "| bound N·m | scenario | " + " | ".join(KINDS) + " |",
        "| --- | --- | " + " | ".join("---" for _ in KINDS) + " |",
    ]
    for b in bounds + ["default"]:
        key = b if b == "default" else f"{b:g}"
        for scenario in SCENARIOS:
            cells = []
            for kind in KINDS:
                cell = doc.get(key, {}).get(kind, {}).get(scenario)
                if cell is None:
                    cells.append("")
                    continue
                text = f"{cell['worst_ratio']:.3g} / {cell['median']['chattering']:.3f}"
                cells.append(f"**{text}**" if cell.get("meets", cell.get("meets_v2")) else text)
            label = f"{STUDY.baseline_label} (DSC: c3 = 45)" if key == "default" else key
            lines.append(f"| {label} | {scenario} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contract", default="v2", choices=sorted(STUDIES))
    parser.add_argument("--bounds", default=None, help="chattering bounds, N·m (default: the contract's sweep)")
    parser.add_argument("--kinds", default=",".join(KINDS))
    parser.add_argument("--budget", type=int, default=80, help="trials per controller and bound (default 80)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--retune", action="store_true", help="tune again what is already stored")
    parser.add_argument("--sampler", default="lhs-local", choices=("lhs-local", "tpe"))
    parser.add_argument("--no-tune", action="store_true", help="evaluate and draw what is stored")
    args = parser.parse_args(argv)
    global STUDY
    STUDY = STUDIES[args.contract]
    bounds = [float(b) for b in args.bounds.split(",")] if args.bounds else list(STUDY.bounds)
    kinds = args.kinds.split(",")
    STUDY.out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    if not args.no_tune:
        tune_missing(bounds, kinds, args.budget, args.retune, args.workers, args.sampler)
    print(f"tuning: {time.perf_counter() - began:.0f} s wall", flush=True)
    if STUDY.bound in bounds and tuned_path(STUDY.bound).exists():
        shutil.copyfile(tuned_path(STUDY.bound), STUDY.stored_path)
        print(f"stored the {STUDY.bound:g} N·m run as {os.path.relpath(STUDY.stored_path, ROOT)}")
    doc = evaluate(bounds, kinds)
    for path in draw(doc):
        print(f"figure: {os.path.relpath(path, ROOT)}")
    text = markdown(doc, args.budget)
    print(text)
    if STUDY.doc.exists():
        replace_marked(STUDY.doc, BEGIN, END, text)
    print(f"total: {time.perf_counter() - began:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
