"""Replanning benchmark on the shipped room: a lidar scan folded into the costmap, and a replan on the move.

    python benchmarks/bench_replan.py [--repeats N] [--json OUT.json]

Scan → costmap (the experiment's ``Sensing.fold``: the core's LayeredCostmap marks the echoes the map does not
explain and re-inflates the window they can change, both costmaps handed out), with 360 and 720 beams:
- "first sight": the scan in which the carton stack is first seen, folded into a fresh costmap each repeat;
- "steady": every scan of the run after the first (mostly nothing new);
- "all new": a 360°/720-point scan of the room with an empty map (every echo is new: the worst case).
Its peer in the same run: what the experiment did before, the whole map recomputed per scan with SciPy's
exact distance transform (the marked cells, the unseen margin's growth, inflation of both maps).

Replan (``Sensing.plan`` from a moving reference state: the planning chain, A* → shortcut → clothoid corners →
time law → point C's reference every 1 ms, on the planning costmap with the cartons as first seen), from
the states of the first route between the corridor and the cartons; with the core's chain alone and A* alone
beside it. Medians over repeats and states; the machine's load is printed (a 2-core box shared with others).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

import afdsc
from afdsc import _core
from afdsc.experiment.config import MissionConfig
from afdsc.experiment.room import load_room
from afdsc.experiment.sensing import Sensing
from afdsc.nav.maps.costmap import inflate_occupancy
from afdsc.nav.maps.rosmap import OCCUPIED, OccupancyMap
from afdsc.nav.route import StartState, plan_route
from afdsc.sim.lidar import LidarConfig


def timed(function, repeats):
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        function()
        times.append(time.perf_counter() - began)
    return times


def scipy_costmaps(room, config, marked):
    """The experiment's costmap update before the layered costmap: both maps from scratch with SciPy."""
    frame = room.known.frame

    def costmap(obstacles):
        data = room.known.data.copy()
        data[obstacles] = OCCUPIED
        return inflate_occupancy(OccupancyMap(data, frame), config.inflation())

    seen = costmap(marked)
    grown = distance_transform_edt(~marked, sampling=frame.resolution) <= config.unseen_margin
    return costmap(grown), seen


def route_scans(room, config, beams):
    """The first route's scans every 0.1 s: (pose, scan) from the true pose of C."""
    sensing = Sensing(replace(config, lidar=LidarConfig(beams=beams)), room, config.limits(0.05))
    costmap = inflate_occupancy(room.known, config.inflation())
    start = room.start
    centre = (start[0] - 0.05 * np.cos(start[2]), start[1] - 0.05 * np.sin(start[2]))
    route = plan_route(costmap, StartState(*centre, start[2]), room.goal, config.limits(0.05), cost_multiplier=10.0)
    ref = route.reference
    every = int(round(0.1 / config.ts))
    return sensing, ref, [(k, sensing.lidar.scan(ref.pose[k], stamp=k * config.ts)) for k in range(0, len(ref), every)]


def fresh_sensing(config, room, beams=360):
    """A Sensing whose layered costmap is built (outside the timing, as before a run)."""
    sensing = Sensing(replace(config, lidar=LidarConfig(beams=beams)), room, config.limits(0.05))
    assert sensing.layers.marked_count == 0
    return sensing


def bench_fold(room, config, beams, repeats):
    sensing, ref, scans = route_scans(room, config, beams)
    ahead = {k: (ref.x[k::5], ref.y[k::5]) for k, _ in scans}  # the run checks every 5th sample ahead
    # the first scan that marks something, folded into a fresh costmap each time
    probe = fresh_sensing(config, room, beams)
    k0, scan0 = next((k, scan) for k, scan in scans if probe.fold(scan, 0.0, *ahead[k])["update_ms"] is not None)
    firsts, peers = [], []
    for _ in range(repeats):
        probe = fresh_sensing(config, room, beams)
        began = time.perf_counter()
        result = probe.fold(scan0, k0 * config.ts, *ahead[k0])
        firsts.append(time.perf_counter() - began)
        began = time.perf_counter()
        scipy_costmaps(room, config, result["marked"])
        peers.append(time.perf_counter() - began)
    # steady state: every scan of the route in turn, on fresh costmaps
    steady = []
    for _ in range(max(1, repeats // 5)):
        probe = fresh_sensing(config, room, beams)
        for k, scan in scans:
            began = time.perf_counter()
            probe.fold(scan, k * config.ts, *ahead[k])
            steady.append(time.perf_counter() - began)
    # every echo new: the room's walls seen out to 12 m with a map that has none of them
    wide = Sensing(replace(config, lidar=LidarConfig(beams=beams), marking_range=12.0), room, config.limits(0.05))
    scan = wide.lidar.scan(ref.pose[len(ref) // 2])
    x, y, theta = scan.sensor_pose
    all_new, new_cells = [], 0
    for _ in range(repeats):
        layers = _core.LayeredCostmap(
            np.zeros(room.known.shape, np.uint8),
            room.resolution,
            room.origin,
            inscribed_radius=config.robot_radius,
            inflation_radius=config.inflation_radius,
            cost_scaling_factor=config.cost_scaling,
            known_margin=config.known_margin,
            unseen_margin=config.unseen_margin,
        )
        began = time.perf_counter()
        _, new_cells = layers.fold_scan(x, y, theta, scan.angle_increment, scan.ranges, scan.range_min, 12.0)
        layers.planning(), layers.seen()
        all_new.append(time.perf_counter() - began)
    return {
        "beams": beams,
        "first_sight_ms": 1e3 * statistics.median(firsts),
        "first_sight_scipy_ms": 1e3 * statistics.median(peers),
        "steady_ms": 1e3 * statistics.median(steady),
        "steady_max_ms": 1e3 * max(steady),
        "all_new_ms": 1e3 * statistics.median(all_new),
        "all_new_cells": new_cells,
    }


def bench_replan(room, config, repeats):
    sensing, ref, scans = route_scans(room, config, 360)
    fresh = fresh_sensing(config, room)
    sight = next(k for k, scan in scans if fresh.fold(scan, 0.0, ref.x[k::5], ref.y[k::5])["update_ms"] is not None)
    planning, _ = fresh.costmaps()
    frame = planning.frame
    limits = fresh.limits
    # moving states of the first route from first sight until 1.5 s later
    states = []
    for k in range(sight, min(sight + 1500, len(ref)), 150):
        x, y = ref.x[k], ref.y[k]
        states.append(StartState(x, y, ref.theta[k], ref.v[k], ref.omega[k]))
    whole, chain, astar, samples = [], [], [], []
    for state in states:
        result = fresh.plan(state)
        assert result["reference"] is not None, result["error"]
        samples.append(len(result["reference"].t))
        whole += timed(lambda s=state: fresh.plan(s), repeats)

        def core(s=state):
            return _core.plan_route(
                planning.costs,
                frame.resolution,
                frame.origin,
                (s.x, s.y),
                room.goal,
                theta=s.theta,
                v=s.v,
                omega=s.omega,
                max_speed=limits.max_speed,
                max_acceleration=limits.max_acceleration,
                max_yaw_rate=limits.max_yaw_rate,
                max_yaw_acceleration=limits.max_yaw_acceleration,
                dt=limits.dt,
                cost_multiplier=config.cost_multiplier,
            )

        route = core()
        chain += timed(core, repeats)
        start_cell, goal_cell = tuple(route.path[0]), tuple(route.path[-1])
        astar += timed(
            lambda a=start_cell, b=goal_cell: afdsc.plan(planning.costs, a, b, cost_multiplier=10.0), repeats
        )
    return {
        "states": len(states),
        "samples_median": int(statistics.median(samples)),
        "replan_ms": 1e3 * statistics.median(whole),
        "replan_max_ms": 1e3 * max(whole),
        "chain_ms": 1e3 * statistics.median(chain),
        "astar_ms": 1e3 * statistics.median(astar),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
    ).stdout.strip()
    print(f"afdsc {afdsc.__version__}, python {platform.python_version()}, {platform.machine()}, commit {commit}")
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    room = load_room()
    config = MissionConfig()
    folds = [bench_fold(room, config, beams, args.repeats) for beams in (360, 720)]
    replan = bench_replan(room, config, args.repeats)
    print()
    print(f"{'scan → costmap':<44}{'360 beams':>12}{'720 beams':>12}")
    for key, label in (
        ("first_sight_ms", "first sight of the cartons, ms (median)"),
        ("first_sight_scipy_ms", "  the same, whole map with SciPy, ms"),
        ("steady_ms", "every scan of the route, ms (median)"),
        ("steady_max_ms", "every scan of the route, ms (max)"),
        ("all_new_ms", "every echo new (empty map), ms (median)"),
    ):
        print(f"{label:<44}{folds[0][key]:>12.3f}{folds[1][key]:>12.3f}")
    print(f"{'  cells newly marked in that scan':<44}{folds[0]['all_new_cells']:>12}{folds[1]['all_new_cells']:>12}")
    ratio = folds[0]["first_sight_scipy_ms"] / folds[0]["first_sight_ms"]
    print(f"first sight, 360 beams: layered costmap {ratio:.0f}× faster than the whole map with SciPy")
    print()
    print(
        f"replan on the move, {replan['states']} states × {args.repeats} repeats, ~{replan['samples_median']} samples:"
    )
    print(
        f"  Sensing.plan (chain + point C's reference), ms: median {replan['replan_ms']:.2f}, max {replan['replan_max_ms']:.2f}"
    )
    print(f"  the core's chain alone (_core.plan_route), ms: median {replan['chain_ms']:.2f}")
    print(f"  A* alone (afdsc.plan), ms: median {replan['astar_ms']:.3f}")
    total = folds[0]["first_sight_ms"] + replan["replan_ms"]
    print(f"  scan at first sight → costmap → new reference, ms (sum of medians): {total:.2f}")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.json:
        args.json.write_text(json.dumps({"commit": commit, "fold": folds, "replan": replan}, indent=1))


if __name__ == "__main__":
    main()
