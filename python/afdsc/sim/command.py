"""The ``afdsc simulate`` verb: one scenario of the study, seeds, metrics.json and figures."""

from __future__ import annotations

import argparse
import os

from afdsc.common import checks
from afdsc.common.arguments import parse_seeds
from afdsc.contract import CONTRACTS, DEFAULT_CONTRACT
from afdsc.control.presets import KINDS
from afdsc.sim.scenarios import SCENARIOS
from afdsc.sim.study import simulate, summary, write_outputs


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", choices=sorted(SCENARIOS), help="which scenario to run")
    parser.add_argument("--controller", choices=KINDS, default="afdsc")
    parser.add_argument(
        "--contract",
        choices=CONTRACTS,
        default=DEFAULT_CONTRACT,
        help="benchmark contract (docs/spec.md): v1 (default, the paper's study), v2 (friction-limited floor, "
        "one period of delay, 2 ms drive lag; adds slip_fraction and torque_hf_rms_nm) or v3 (v2 on a friction "
        "circle per driven wheel with a creep band, an IMU read by the controller; adds slip_fraction_start, "
        "peak_torque_nm_run and diverged)",
    )
    parser.add_argument(
        "--creep-speed",
        type=float,
        default=None,
        metavar="M_S",
        help="with --contract v3: the tyre's creep band ε in m/s (default 0.005; the sensitivity cases are 0.002 "
        "and 0.02)",
    )
    parser.add_argument(
        "--variant",
        default=None,
        help="gain set: 'tuned' (v1's default), 'tuned-w1' (heading weight 1), 'paper' (afdsc/dsc), 'start', "
        "'default' (afdsc.Controller(); v2's default for afdsc/dsc), 'tuned-v2' (v2's default for smc/kanayama), "
        "'v3' (v3's default for afdsc/dsc), 'v3-terrain' (afdsc: preset v3 with c3 scheduled on the terrain), "
        "'tuned-v3' (tuned under v3; v3's default for smc/kanayama)",
    )
    parser.add_argument("--seeds", default="0-9", help="seeds, e.g. 0-9 (the contracts' seeds) or 0,3,5")
    parser.add_argument("--out", default=None, help="output folder (default: sim-out/SCENARIO-CONTROLLER)")
    parser.add_argument(
        "--duration", type=float, default=None, help="override the scenario's 20 s (outside contract v1)"
    )
    parser.add_argument("--no-plots", action="store_true", help="write metrics.json only")


def run_simulate_verb(args: argparse.Namespace) -> int:
    if args.creep_speed is not None:
        if args.contract != "v3":
            checks.fail(
                "--creep-speed", f"the tyre's creep band is contract v3's; add --contract v3 (got {args.contract})"
            )
        checks.check_range("--creep-speed", args.creep_speed, 1e-5, 1.0)
    run = simulate(
        args.scenario,
        args.controller,
        args.variant,
        parse_seeds(args.seeds, "--seeds"),
        args.duration,
        contract=args.contract,
        creep_speed=args.creep_speed,
    )
    out = args.out or os.path.join("sim-out", f"{args.scenario}-{args.controller}")
    written = write_outputs(run, out, plots=not args.no_plots)
    m, doc = run.median, summary(run)
    mx, rms = m["max_error"], m["rms_error"]
    settle = m["settling_time_s"]
    print(
        f"{run.scenario.name} · {run.controller} ({run.variant}) · contract {run.contract} · seeds {args.seeds} · "
        f"{run.wall_time_s:.1f} s wall"
    )
    print(
        f"  median max |e|: x {mx['x'] * 1e3:.2f} mm, y {mx['y'] * 1e3:.2f} mm, θ {mx['theta'] * 1e3:.2f} mrad; "
        f"rms: {rms['x'] * 1e3:.2f} mm, {rms['y'] * 1e3:.2f} mm, {rms['theta'] * 1e3:.2f} mrad"
    )
    print(
        f"  settling {'never' if settle is None else f'{settle:.3f} s'}, peak |τ| {m['peak_torque_nm']:.2f} N·m, "
        f"∫τ² {m['effort']:.1f}, chattering {m['chattering']:.4f} N·m/period"
    )
    if run.contract in ("v2", "v3"):
        slip = m["slip_fraction"]
        print(
            f"  slip fraction {'n/a' if slip is None else f'{slip * 100:.2f} %'}, "
            f"high-frequency torque RMS {m['torque_hf_rms_nm']:.4f} N·m"
        )
    if run.contract == "v3":
        start = m["slip_fraction_start"]
        print(
            f"  tyre creep band {run.plant.traction.creep_speed * 1e3:g} mm/s; slip fraction over the start "
            f"{'n/a' if start is None else f'{start * 100:.2f} %'}, peak |τ| over the run "
            f"{m['peak_torque_nm_run']:.2f} N·m, {doc['diverged_runs']} of {len(run.seeds)} runs diverged"
        )
    verdict = doc["table2"]
    if verdict is not None:
        failed = [name for name, ok in verdict["conditions"].items() if ok is False]
        met = {True: "meets", False: "misses", None: "cannot judge"}[verdict["meets"]]
        print(
            f"  {met} Table 2 case {verdict['case']} under contract {run.contract}"
            + (f" (fails: {', '.join(failed)})" if failed else "")
        )
    if not run.reference.feasible:
        print(f"  WARNING: {doc['infeasible_reference']['warning']}")
    for path in written:
        print(f"  wrote {path}")
    return 0


__all__ = ["add_simulate_arguments", "run_simulate_verb"]
