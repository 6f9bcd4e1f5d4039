"""Contract v3 in the simulator (afdsc.sim, afdsc.metrics, afdsc.contract, afdsc simulate, campaigns, tuning, the
room): the plant under v3 against the core's own rule, simulate's loop against the core's closed loop (the IMU
included), the IMU's streams apart from the pose noise's, the added metrics against their definitions, metrics.json,
its verdict and the CLI switch, the baselines' IMU, the campaign spec's v3 fields and v3's tuning constraints."""

from __future__ import annotations

import json

import numpy as np
import pytest

import afdsc
from afdsc import _core
from afdsc.campaigns import tuning
from afdsc.campaigns.spec import spec_from_mapping, sweep_points
from afdsc.campaigns.store import Provenance, result_schema, task_rows
from afdsc.campaigns.tasks import plan_tasks
from afdsc.cli import main
from afdsc.contract import (
    V3_IMU_BIAS,
    V3_MAP_WINDOW,
    meets_table2,
    peak_torque_bound,
    table2_conditions,
)
from afdsc.control import presets
from afdsc.control.baselines import NominalModel, make_tracker
from afdsc.metrics import diverged, start_slip_fraction
from afdsc.sim import sensors as sensors_module
from afdsc.sim import study
from afdsc.sim.batch import RunBatch, metric_columns
from afdsc.sim.batch_loop import run_batch
from afdsc.sim.plant import Plant, PlantConfig, Traction, contract_plant, for_contract, grip_torque_bound
from afdsc.sim.scenarios import SCENARIOS
from afdsc.sim.sensors import SensorConfig, Sensors, generators

V3_KEYS = {"slip_fraction", "torque_hf_rms_nm", "slip_fraction_start", "peak_torque_nm_run", "chattering"}


def test_for_contract_is_the_cores_v3_rule():
    """A PlantConfig under v3 steps exactly like the core's own contract="v3" plant (v2's floor and drive, a
    friction circle per driven wheel of 5 mm/s); a scenario's wet band is kept, a given creep band too."""
    rng = np.random.default_rng(5)
    for base in (PlantConfig(mass=30.0), SCENARIOS["slip"].plant):
        poses = rng.normal(0, 0.3, (3, 3))
        ours = Plant(for_contract(base, "v3"), poses)
        core = _core.Plant(poses, **dict(base.core_kwargs(), contract="v3"))
        assert repr(ours.core) == repr(core)
        for _ in range(100):
            tau = rng.normal(0, 4, (3, 2))
            ours.step(tau, 1e-3)
            core.step(tau, 1e-3)
        np.testing.assert_array_equal(ours.states, core.states)
        np.testing.assert_array_equal(ours.slid_in_step, core.slid_in_step)
        np.testing.assert_array_equal(ours.lateral_acceleration, core.lateral_acceleration)
    v3 = contract_plant("A", "v3")
    assert (v3.traction.mu, v3.traction.creep_speed, v3.wheel_inertia, v3.actuator_delay) == (0.8, 0.005, 0.002, 1)
    assert for_contract(SCENARIOS["slip"].plant, "v3").traction.patch.mu == 0.15
    assert for_contract(PlantConfig(), "v3", creep_speed=0.02).traction.creep_speed == 0.02
    kept = PlantConfig(wheel_inertia=0.002, traction=Traction(creep_speed=0.002))
    assert for_contract(kept, "v3").traction.creep_speed == 0.002
    with pytest.raises(ValueError, match="^creep_speed"):
        for_contract(PlantConfig(), "v2", creep_speed=0.02)
    with pytest.raises(ValueError, match="^creep_speed"):
        Traction(creep_speed=0.0)


def test_the_imu_has_a_stream_of_its_own_and_v1_v2_draw_nothing_from_it(monkeypatch):
    """The IMU's biases and noise come from each seed's third stream: the pose noise and the disturbance are
    the same draws under every contract, and a v1 or v2 run never touches the IMU (its numbers cannot move)."""
    seeds = [0, 7]
    streams = generators(seeds)
    for name, index in (("pose", 0), ("disturbance", 1), ("imu", 2)):
        for g, seed in zip(streams[name], seeds):
            expected = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[index]).standard_normal(5)
            np.testing.assert_array_equal(g.standard_normal(5), expected)
    a, b = (Sensors(SensorConfig(), seeds, 0.06, 0.3) for _ in range(2))
    b.imu_bias(), b.imu_noise(100)  # drawing the IMU leaves the pose noise as it was
    np.testing.assert_array_equal(a.pose_noise(50), b.pose_noise(50))
    bias = Sensors(SensorConfig(), list(range(200)), 0.06, 0.3).imu_bias()
    assert np.all(np.abs(bias) <= V3_IMU_BIAS) and np.all(bias.max(axis=0) > 0.8 * np.array(V3_IMU_BIAS))
    np.testing.assert_array_equal(bias[:2], Sensors(SensorConfig(), [0, 1], 0.06, 0.3).imu_bias())  # per seed

    def refuse(*_):
        raise AssertionError("a run without an IMU drew from the IMU stream")

    monkeypatch.setattr(Sensors, "imu_bias", refuse)
    monkeypatch.setattr(Sensors, "imu_noise", refuse)
    monkeypatch.setattr(sensors_module, "draw_imu_bias", refuse)
    for contract in ("v1", "v2"):
        study.simulate("paper-b50", seeds=(0,), duration=0.05, contract=contract)
        gains = json.dumps(presets.gains_for("afdsc", presets.default_variant("afdsc", contract)))
        run_batch(RunBatch("paper-a", "afdsc", gains, points=((),), seeds=(0,), duration=0.05, contract=contract))


@pytest.mark.parametrize(
    "scenario, controller, variant, duration, point",
    [
        ("paper-b50", "afdsc", "v3", 0.8, ("mass", 20.0)),  # the core's law given the IMU, the disturbance
        ("paper-a", "smc", "start-v2", 1.0, ("mu", 0.4)),  # a NumPy law called back with the IMU's readings
        ("paper-b", "kanayama", "start-v2", 1.0, ("creep_speed", 0.02)),  # the sensitivity case's band
    ],
)
def test_simulate_equals_the_cores_loop_under_v3(monkeypatch, scenario, controller, variant, duration, point):
    """simulate(..., contract="v3") (its own Python loop: the IMU read from the plant in Python) gives what a
    campaign batch gives (the core's ClosedLoop(contract="v3") reading its IMU itself), at the scenario and at a
    swept point, every v3 metric included."""
    from dataclasses import replace

    from afdsc.sim import scenarios
    from afdsc.sim.batch_loop import plant_for

    gains = presets.gains_for(controller, variant)
    batch = RunBatch(scenario, controller, json.dumps(gains), ((), (point,)), (0, 3), duration, contract="v3")
    rows = run_batch(batch)
    kwargs = dict(seeds=(0, 3), duration=duration, gains=gains, record_c3=False, contract="v3")
    expected = list(study.simulate(scenario, controller, **kwargs).per_seed)
    name, value = point
    swept = plant_for(for_contract(scenarios.SCENARIOS[scenario].plant, "v3"), {name: value})
    monkeypatch.setitem(scenarios.SCENARIOS, scenario, replace(scenarios.SCENARIOS[scenario], plant=swept))
    expected += study.simulate(scenario, controller, **kwargs).per_seed
    for row, want in zip(rows, expected):
        assert row["seed"] == want["seed"]
        for axis in ("x", "y", "theta"):
            assert row[f"max_error_{axis}"] == pytest.approx(want["max_error"][axis], rel=1e-9, abs=1e-12)
        for key in ("peak_torque_nm", "effort", "chattering", "torque_hf_rms_nm", "slip_fraction"):
            assert row[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
        assert row["slip_fraction_start"] == want["slip_fraction_start"]
        assert row["peak_torque_nm_run"] == want["peak_torque_nm_run"]
        assert row["diverged"] == want["diverged"]
        assert row["settling_time_s"] == pytest.approx(want["settling_time_s"], abs=1e-9)
    assert rows[0]["max_error_x"] != rows[2]["max_error_x"]  # the point did something


def test_the_added_metrics_follow_their_definitions():
    """slip_fraction_start, peak_torque_nm_run and diverged (0.5 m) against the core's streamed metrics and by
    hand."""
    rng = np.random.default_rng(6)
    dt, steps, n = 1e-3, 3000, 3
    t = np.arange(steps + 1) * dt
    slid = rng.random((steps + 1, n)) < 0.3
    error = np.zeros((steps + 1, n, 3))
    error[:, 1, 0] = 0.4  # within 0.5 m
    error[1500, 2, :2] = 0.4  # 0.57 m once
    torque = rng.normal(0, 1, (steps + 1, n, 2))
    stream = _core.StreamingMetrics(n, window=(2.0, 3.0), dt=dt, diverged_error=0.5)
    for k in range(steps + 1):
        stream.update(t[k], t[k] + dt, error[k], torque[k])
        if k < steps:
            stream.record_sliding(t[k], slid[k])
    core = stream.summary()
    for i in range(n):
        assert start_slip_fraction(t, slid[:, i]) == core["slip_fraction_start"][i]
        assert np.abs(torque[:, i]).max() == core["peak_torque_nm_run"][i]
        assert diverged(error[:, i]) == core["diverged"][i]
    assert list(core["diverged"]) == [False, False, True]
    every_fourth = (np.arange(steps + 1) % 4) == 0
    assert start_slip_fraction(t, every_fourth) == pytest.approx(0.25)  # 500 of the 2000 periods in [0, 2)
    assert start_slip_fraction(t[:1], every_fourth[:1]) is None
    assert diverged(np.full((3, 3), np.nan))


def test_table2_under_v3():
    """v3's conditions: v2's, the start's slip, chattering 0.1 N·m and the run's peak within 1.25 μ N_w r."""
    assert peak_torque_bound(10.0, 0.8, 0.06) == pytest.approx(1.25 * 0.8 * 0.4 * 10 * 9.81 * 0.06)
    assert peak_torque_bound(10.0, 0.8, 0.06) == pytest.approx(2.354, abs=1e-3)
    assert peak_torque_bound(50.0, 0.8, 0.06) == 10.0  # the drive's limit binds first
    assert grip_torque_bound(contract_plant("A", "v3")) == peak_torque_bound(10.0, 0.8, 0.06)
    medians = {
        "max_error": {"x": 1e-3, "y": 1e-3, "theta": 1e-3},
        "settling_time_s": 0.5,
        "slip_fraction": 0.0,
        "chattering": 0.08,
        "slip_fraction_start": 0.04,
        "peak_torque_nm_run": 2.0,
    }
    assert meets_table2(medians, "A", "v3", 2.35) and meets_table2(medians, "A", "v2")
    for change, failing in (
        ({"chattering": 0.2}, "chattering"),
        ({"slip_fraction_start": 0.06}, "slip_fraction_start"),
        ({"peak_torque_nm_run": 2.4}, "peak_torque_run"),
        ({"settling_time_s": 0.7}, "settling"),
    ):
        conditions = table2_conditions(dict(medians, **change), "A", "v3", 2.35)
        assert [k for k, ok in conditions.items() if not ok] == [failing]
    assert meets_table2(dict(medians, chattering=0.2), "A", "v2")  # v2's bound is 0.3
    assert meets_table2(medians, "A", "v3") is None  # no bound given for the peak torque


def test_metrics_json_under_v3_names_its_metrics_the_creep_band_and_the_verdict(tmp_path, capsys):
    out = tmp_path / "a"
    args = ["simulate", "paper-a", "--contract", "v3", "--seeds", "0,1", "--duration", "2.5", "--no-plots"]
    assert main(args + ["--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["contract"] == "v3" and doc["variant"] == "v3" and doc["in_contract"] is True
    assert V3_KEYS <= set(doc["median"]) and "diverged" not in doc["median"]
    for block in doc["per_seed"]:
        assert V3_KEYS | {"diverged"} <= set(block) and "peak_torque_whole_run_nm" not in block
        assert 0.0 <= block["slip_fraction_start"] <= 1.0 and block["peak_torque_nm_run"] >= block["peak_torque_nm"]
    assert doc["diverged_runs"] == sum(b["diverged"] for b in doc["per_seed"])
    assert doc["plant"]["traction"]["creep_speed"] == 0.005 and doc["plant"]["actuator_delay"] == 1
    verdict = doc["table2"]
    assert verdict["case"] == "A" and verdict["peak_torque_bound_nm"] == pytest.approx(2.354, abs=1e-3)
    assert set(verdict["conditions"]) == {
        "max_error",
        "settling",
        "slip_fraction",
        "chattering",
        "slip_fraction_start",
        "peak_torque_run",
    }
    assert verdict["meets"] == all(verdict["conditions"].values())
    printed = capsys.readouterr().out
    assert "creep band 5 mm/s" in printed and "Table 2 case A under contract v3" in printed
    # the sensitivity cases' band, on the command line; v2's document keeps its box (no creep band)
    assert main(args + ["--creep-speed", "0.02", "--out", str(tmp_path / "b")]) == 0
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["plant"]["traction"]["creep_speed"] == 0.02
    main(
        [
            "simulate",
            "paper-a",
            "--contract",
            "v2",
            "--seeds",
            "0",
            "--duration",
            "2.5",
            "--no-plots",
            "--out",
            str(tmp_path / "c"),
        ]
    )
    v2 = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert "creep_speed" not in v2["plant"]["traction"] and "slip_fraction_start" not in v2["median"]
    assert set(v2["table2"]["conditions"]) == {"max_error", "settling", "slip_fraction", "chattering"}


def test_the_creep_band_option_needs_v3_and_a_speed(capsys):
    for extra in (["--creep-speed", "0.02"], ["--contract", "v3", "--creep-speed", "-1"]):
        assert main(["simulate", "paper-a", "--seeds", "0", "--duration", "0.1", "--no-plots"] + extra) == 2
        assert capsys.readouterr().err.count("--creep-speed") == 1


def test_the_baselines_read_the_imu_under_v3():
    """SMC and Kanayama use the gyro's yaw rate as ω (the encoders' v kept) when their gains say so, the
    encoders' ω by default; AFDSC hands both IMU readings to the core's law."""
    rng = np.random.default_rng(8)
    n = 4
    pose, ref_pose = rng.normal(0, 0.05, (n, 3)), rng.normal(0, 0.05, (n, 3))
    velocity, yaw_rate, accel = rng.normal(0, 0.5, (n, 2)), rng.normal(0, 0.5, n), rng.normal(0, 1, (n, 2))
    reference = [rng.normal(0, 0.5, (n, 3)), rng.normal(0, 0.5, (n, 3)), rng.normal(0, 0.5, (n, 2))]
    reference.append(rng.normal(0, 0.5, (n, 2)))
    gyro_velocity = np.column_stack([velocity[:, 0], yaw_rate])
    imu = dict(yaw_rate=yaw_rate, accel=accel)
    for kind in ("smc", "kanayama"):
        gains = presets.gains_for(kind, "tuned-v2")
        encoders = make_tracker(kind, n, gains).step(pose, velocity, ref_pose, *reference)
        np.testing.assert_array_equal(
            make_tracker(kind, n, gains).step(pose, velocity, ref_pose, *reference, **imu), encoders
        )
        gyro = dict(gains, gyro=True)
        with_gyro = make_tracker(kind, n, gyro).step(pose, velocity, ref_pose, *reference, **imu)
        np.testing.assert_array_equal(
            with_gyro, make_tracker(kind, n, gyro).step(pose, gyro_velocity, ref_pose, *reference)
        )
        assert not np.array_equal(with_gyro, encoders)
    gains = presets.gains_for("afdsc", "default")
    core = make_tracker("afdsc", n, gains, NominalModel())
    tau = core.step(pose, velocity, ref_pose, *reference, yaw_rate=yaw_rate, accel=accel)
    direct = make_tracker("afdsc", n, gains, NominalModel()).batch_controller
    np.testing.assert_array_equal(
        tau, direct.step(pose, velocity, ref_pose, reference[0], reference[1], yaw_rates=yaw_rate, accels=accel)
    )


def test_a_v3_campaign_spec_sweeps_the_map_with_its_window():
    spec = spec_from_mapping(
        {
            "name": "map",
            "contract": "v3",
            "metric_window_start": V3_MAP_WINDOW[0],
            "duration": V3_MAP_WINDOW[1],
            "scenarios": ["paper-a"],
            "controllers": {"afdsc": "default", "kanayama": "tuned-v2"},
            "seeds": "0-1",
            "sweep": {"parameters": {"plant.mass": [5, 60], "plant.mu": [0.1, 1.0], "plant.creep_speed": [0.002]}},
        }
    )
    tasks = plan_tasks(spec)
    assert {t.batch.contract for t in tasks} == {"v3"} and {t.batch.window for t in tasks} == {(4.0, 20.0)}
    moved = plan_tasks(spec_from_mapping(dict(spec_data(spec), metric_window_start=2.0)))
    assert {t.task_id for t in tasks}.isdisjoint(t.task_id for t in moved)  # the window is part of a task's identity
    names = result_schema(spec).names
    assert {"slip_fraction_start", "peak_torque_nm_run", "metric_window_start_s"} <= set(names)
    metrics = dict.fromkeys(metric_columns("v3"), 0.0)
    metrics.update(settling_time_s=None, diverged=False, slip_fraction_start=0.1)
    timing = dict(wall_time_s=0.0, task_wall_time_s=0.0, task_cpu_time_s=0.0, robot_steps=1)
    raw = [dict(metrics, seed=s, **timing) for _ in tasks[0].batch.points for s in tasks[0].batch.seeds]
    rows = task_rows(spec, tasks[0], raw, Provenance("0", "commit", "v3"), sweep_points(spec))
    assert {r["metric_window_start_s"] for r in rows} == {4.0} and rows[0]["slip_fraction_start"] == 0.1
    v2 = spec_from_mapping(dict(spec_data(spec), contract="v2", sweep={"parameters": {"plant.mu": [0.5]}}))
    assert "slip_fraction_start" not in result_schema(v2).names  # v1 and v2 rows keep their columns
    for change, field in (
        ({"contract": "v2"}, "sweep.parameters.plant.creep_speed"),
        ({"metric_window_start": 20.0}, "metric_window_start"),
        ({"metric_window_start": "4"}, "metric_window_start"),
    ):
        with pytest.raises(ValueError) as error:
            spec_from_mapping(dict(spec_data(spec), **change))
        assert str(error.value).startswith(field + ":")


def spec_data(spec) -> dict:
    return {
        "name": spec.name,
        "contract": spec.contract,
        "metric_window_start": spec.metric_window_start,
        "duration": spec.duration,
        "scenarios": list(spec.scenarios),
        "controllers": {e.kind: e.variant for e in spec.controllers},
        "seeds": list(spec.seeds),
        "sweep": {"parameters": {p.name: list(p.values) for p in spec.parameters}},
    }


def test_tuning_under_v3_keeps_its_bounds_as_constraints():
    row = {
        "max_error_x": 0.0019,
        "max_error_y": 0.0,
        "max_error_theta": 0.0,
        "settling_time_s": 0.5,
        "peak_torque_nm": 2.0,
        "chattering": 0.08,
        "slip_fraction": 0.0,
        "slip_fraction_start": 0.02,
        "peak_torque_nm_run": 2.0,
    }
    assert tuning.scenario_score([row], "paper-a", 10.0, "v3", 0.1)[0] == pytest.approx(0.5 / 0.6)
    score, detail = tuning.scenario_score([dict(row, slip_fraction_start=0.1)], "paper-a", 10.0, "v3", 0.1)
    assert score == pytest.approx(0.5 / 0.6 + 2.0) and detail["excess"]["slip_start_excess"] == pytest.approx(0.05)
    score, detail = tuning.scenario_score([dict(row, peak_torque_nm_run=4.7088)], "paper-a", 10.0, "v3", 0.1)
    assert score == pytest.approx(0.5 / 0.6 + 2.0, abs=1e-3) and detail["excess"]["peak_torque_run_excess"] > 0
    # paper-b50's 50 kg: its grip torque is past the drive's limit
    assert tuning.scenario_score([dict(row, peak_torque_nm_run=9.9)], "paper-b50", 10.0, "v3", 0.1)[0] < 1.0
    config = tuning.TuneConfig("afdsc", ("paper-a",), 2, variant="tuned-v3", contract="v3")
    assert config.chattering_bound == 0.1 and config.seeds == tuning.V2_TUNING_SEEDS
    assert tuning.constraint_names(config) == [
        "peak_torque_excess",
        "chattering_excess",
        "slip_excess",
        "slip_start_excess",
        "peak_torque_run_excess",
    ]
    assert tuning.start_gains("smc", "tuned-v3") == presets.v2_start_gains("smc")
    # AFDSC and DSC start from preset v3 itself (written out), their estimator's ranges around v3's values
    assert tuning.start_gains("afdsc", "tuned-v3") == presets.v3_start_gains("afdsc")
    start = presets.controller_from_json(presets.controller_kwargs("afdsc", presets.v3_start_gains("afdsc")))
    assert start.config == afdsc.Controller(preset="v3").config
    dsc = presets.controller_from_json(presets.controller_kwargs("dsc", presets.gains_for("dsc", "start-v3")))
    assert dsc.config["fuzzy"] is False and dsc.config["c3"] == [45.0] * 3 and dsc.config["governor"] is not None
    for name, low, high in tuning.SPACES[("afdsc", "tuned-v3")]:
        assert low <= tuning.read_parameter(presets.v3_start_gains("afdsc"), name) <= high, name
    with pytest.raises(ValueError, match="^--variant"):
        tuning.TuneConfig("afdsc", ("paper-a",), 2, variant="tuned-v2", contract="v3")


def test_the_room_runs_v3_by_default_and_reads_its_imu():
    """afdsc demo's simulated robot and the board emulator's plant are on v3's tyre; the simulated robot
    reports its IMU (at rest: the run's biases plus noise), the emulator's gyro its own drawn bias."""
    from afdsc.contract import ROOM_EXPERIMENT_CONTRACT
    from afdsc.experiment.config import MissionConfig
    from afdsc.experiment.robots import SimulatedRobot
    from afdsc.link.emulator.process import single_robot_plant

    assert ROOM_EXPERIMENT_CONTRACT == "v3" and MissionConfig().contract == "v3"
    robot = SimulatedRobot(30.0, (0.0, 0.0, 0.0), seed=4, ts=1e-3)
    assert robot.contract == "v3" and robot.config == contract_plant("B", "v3")
    bias = Sensors(SensorConfig(), [4], 0.06, 0.3).imu_bias()[0]
    readings = [robot.read() for _ in range(400)]  # at rest: the plant has not moved between them
    yaw = np.array([r.yaw_rate for r in readings])
    accel = np.array([r.accel for r in readings])
    assert np.mean(yaw) == pytest.approx(bias[0], abs=3e-4) and np.std(yaw) == pytest.approx(1e-3, rel=0.2)
    np.testing.assert_allclose(np.mean(accel, axis=0), bias[1:], atol=6e-3)
    emulated = single_robot_plant(30.0)
    assert emulated.config.traction.creep_speed == 0.005 and emulated.config.actuator_delay == 0
    assert abs(emulated.imu_bias) <= V3_IMU_BIAS[0] and emulated.imu_noise == 1e-3
    assert emulated.imu_bias != single_robot_plant(30.0, seed=1).imu_bias
    with pytest.raises(ValueError, match="^contract"):
        MissionConfig(contract="v9")


def test_cli_tunes_under_v3_into_a_file_that_names_its_contract(tmp_path):
    out = tmp_path / "v3.json"
    args = ["tune", "--contract", "v3", "--controller", "kanayama", "--scenario", "paper-a", "--budget", "2"]
    args += ["--seeds", "100", "--duration", "0.6", "--parallel", "2", "--local", "--out", str(out)]
    assert main(args) == 0
    doc = json.loads(out.read_text())
    entry, procedure = doc["variants"]["tuned-v3"]["kanayama"], doc["procedures"]["tuned-v3/kanayama"]
    assert doc["contract"] == "v3" and entry["contract"] == "v3"
    assert procedure["max_chattering_nm"] == 0.1 and "--contract v3" in procedure["command"]
    assert {"slip_fraction_start", "peak_torque_nm_run"} <= set(entry["detail"]["paper-a"])


def test_the_v3_terrain_variant_is_the_cores_preset_v3_terrain():
    """Variant "v3-terrain" builds afdsc.Controller(preset="v3-terrain") (c3 read from the terrain), torque for
    torque; DSC has no such variant (without its fuzzy system it is DSC under "v3")."""
    gains = presets.gains_for("afdsc", "v3-terrain")
    named = presets.controller_from_json(presets.controller_kwargs("afdsc", gains))
    shipped = afdsc.Controller(preset="v3-terrain")
    assert named.config == shipped.config and named.config["fuzzy_inputs"] == "terrain"
    assert named.config != afdsc.Controller(preset="v3").config
    rng = np.random.default_rng(5)
    for _ in range(200):
        args = (rng.normal(0, 0.02, 3), rng.normal(0, 0.3, 2), [0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.0, 0.0, 0.0])
        np.testing.assert_array_equal(shipped.step(*args), named.step(*args))
    with pytest.raises(ValueError, match="v3-terrain"):
        presets.gains_for("dsc", "v3-terrain")
