"""The Rust controller against the NumPy oracle of the spec, and its Python contract."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import circle_reference, nominal_plant_step
from oracle import PAPER_TABLE, OracleController

import afdsc

START_OFFSET = np.array([0.05, -0.05, 0.05])

CASES = {
    # the paper's law as printed: fuzzy paper table, plain inverse, sgn
    "afdsc-paper": dict(c1=10.0, lam=10.0, c2=0.5, filter_time=0.005, heading_weight=1.0),
    # weighted heading, boundary layer, friction estimate, per-axis gains
    "afdsc-weighted": dict(
        c1=(12.0, 11.0, 4.0),
        lam=(9.0, 8.0, 3.0),
        c2=(0.4, 0.3, 0.2),
        filter_time=0.004,
        heading_weight=0.02,
        boundary_layer=0.02,
        friction_viscous=(0.5, 0.1),
        friction_coulomb=(1.4, 0.4),
    ),
    # fixed-gain DSC
    "dsc": dict(c1=10.0, lam=10.0, c2=0.5, filter_time=0.005, c3=25.0, heading_weight=0.05, boundary_layer=0.01),
}


def make_pair(name):
    kwargs = dict(CASES[name])
    fuzzy_on = not name.startswith("dsc")
    fuzzy = afdsc.FuzzyGain(preset="paper", e_range=0.05, de_range=0.5) if fuzzy_on else None
    rust = afdsc.Controller(preset="paper", fuzzy=fuzzy, **kwargs)
    oracle_fuzzy = (PAPER_TABLE, 0.05, 0.5) if fuzzy_on else None
    return rust, OracleController(**kwargs, fuzzy=oracle_fuzzy)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("use_accel", [False, True], ids=["filtered", "feedforward"])
def test_matches_numpy_oracle_over_a_10000_step_closed_loop(name, use_accel):
    rust, oracle = make_pair(name)
    ts = 0.001
    qd0, _, _ = circle_reference(0.0)
    q, v = qd0 + START_OFFSET, np.zeros(2)
    worst = 0.0
    saturated_steps = 0
    for k in range(10_000):
        qd, qd_dot, qd_ddot = circle_reference(k * ts)
        accel = qd_ddot if use_accel else None
        tau = rust.step(q, v, qd, qd_dot, accel)
        tau_oracle, extra = oracle.step(q, v, qd, qd_dot, accel)
        worst = max(worst, float(np.max(np.abs(tau - tau_oracle))))
        diag = rust.diagnostics
        np.testing.assert_allclose(diag["S"], extra["S"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(diag["c3"], extra["c3"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(diag["alpha_f"], extra["alpha_f"], rtol=0, atol=1e-9)
        saturated_steps += diag["saturated"]
        q, v = nominal_plant_step(q, v, tau, ts)
    assert worst < 1e-9, f"max torque difference {worst:.3e}"
    assert rust.steps == 10_000
    # the run must actually track, or agreement would say little
    qd, _, _ = circle_reference(10_000 * ts)
    assert np.linalg.norm(q[:2] - qd[:2]) < 0.05


def test_defaults_are_the_documented_ones():
    c = afdsc.Controller()
    cfg = c.config
    assert cfg["ts"] == 0.001 and cfg["torque_limit"] == 10.0 and cfg["fuzzy"] is True
    r = c.robot
    assert (r.mass, r.inertia, r.wheel_radius, r.half_track, r.offset, r.com_offset) == (
        10.0,
        0.56,
        0.06,
        0.3,
        0.05,
        0.05,
    )
    assert afdsc.Controller(fuzzy=None).config["fuzzy"] is False


def test_the_default_is_the_v2_controller_and_v1_stays_a_preset():
    """Controller() is AFDSC for contract v2 (the law on the estimator's state); v1's gains stay as presets
    "v1" and "tuned", with no estimator."""
    default, v2, v1 = afdsc.Controller().config, afdsc.Controller(preset="v2").config, afdsc.Controller(preset="v1")
    assert default == v2 and default["estimator"] is not None
    assert v1.config == afdsc.Controller(preset="tuned").config and v1.config["estimator"] is None
    assert afdsc.BatchController(2).config == v2


def test_v1_preset_gains_are_the_tuned_ones_kept_in_the_repository():
    """Preset "v1" is AFDSC-W as tuned for contract v1; the Rust preset and tuned_gains.json must agree."""
    from afdsc.control.presets import tuned_gains

    tuned = tuned_gains()["tuned"]["afdsc"]["gains"]
    cfg = afdsc.Controller(preset="v1").config
    for key in ("c1", "lam", "c2"):
        assert cfg[key] == pytest.approx(tuned[key], rel=1e-15)
    for key in ("filter_time", "heading_weight", "boundary_layer"):
        assert cfg[key] == pytest.approx(tuned[key], rel=1e-15)
    # the fuzzy gain: compare the control surface, which is what the table, universes and outputs make
    fz = tuned["fuzzy"]
    reference = afdsc.FuzzyGain(
        preset=fz["preset"],
        e_range=fz["e_range"],
        de_range=fz["de_range"],
        outputs=[fz["scale"] * z for z in (20, 25, 30, 35, 40)],
    )
    c = afdsc.Controller(preset="v1", torque_limit=1e6)
    rng = np.random.default_rng(5)
    for _ in range(20):
        pose, vel = rng.normal(0, 0.03, 3), rng.normal(0, 0.03, 2)
        c.step(pose, vel, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        d = c.diagnostics
        expected = [reference.evaluate(float(d["e1"][i]), float(d["e1_dot"][i])) for i in range(3)]
        np.testing.assert_allclose(d["c3"], expected, rtol=1e-12)


def test_fuzzy_as_a_mapping_of_fuzzygain_arguments():
    """Gains stored as JSON (e.g. by afdsc tune) go straight into Controller(**gains)."""
    options = {"preset": "paper-bracketed", "e_range": 0.03, "de_range": 0.2, "outputs": [21, 26, 31, 36, 41]}
    from_mapping = afdsc.Controller(fuzzy=options)
    from_object = afdsc.Controller(fuzzy=afdsc.FuzzyGain(**options))
    args = ([0.01, -0.02, 0.03], [0.1, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(from_mapping.step(*args), from_object.step(*args))
    np.testing.assert_array_equal(from_mapping.diagnostics["c3"], from_object.diagnostics["c3"])
    with pytest.raises(ValueError, match="e_range"):
        afdsc.Controller(fuzzy={"e_range": -1.0})
    with pytest.raises(TypeError):
        afdsc.Controller(fuzzy={"universe": 1.0})


def test_paper_preset_is_the_printed_law():
    cfg = afdsc.Controller(preset="paper").config
    assert cfg["c1"] == [10.0] * 3 and cfg["lam"] == [10.0] * 3 and cfg["c2"] == [0.5] * 3
    assert cfg["filter_time"] == 0.005 and cfg["heading_weight"] == 1.0 and cfg["boundary_layer"] == 0.0
    # keywords override the preset
    assert afdsc.Controller(preset="paper", heading_weight=0.01).config["heading_weight"] == 0.01
    with pytest.raises(ValueError, match="preset"):
        afdsc.Controller(preset="best")


def test_step_returns_two_torques_within_the_limit():
    c = afdsc.Controller(torque_limit=2.0)
    tau = c.step([1.0, -1.0, 0.3], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert isinstance(tau, np.ndarray) and tau.shape == (2,) and tau.dtype == np.float64
    assert np.all(np.abs(tau) <= 2.0)
    d = c.diagnostics
    assert d["saturated"] is True
    law = {"e1", "e1_dot", "S", "c3", "alpha_f", "alpha_f_dot", "torque_demand", "saturated"}
    # the default runs the law on the estimator's state, and shows the estimates
    estimates = {"pose_estimate", "velocity_estimate", "disturbance", "mass_estimate", "wheel_slip"}
    assert law | estimates <= set(d)
    assert np.any(np.abs(d["torque_demand"]) > 2.0)
    v1 = afdsc.Controller(preset="v1", torque_limit=2.0)
    v1.step([1.0, -1.0, 0.3], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert set(v1.diagnostics) == law  # the paper's law alone reports its keys as before


def test_accepts_lists_tuples_and_arrays_alike():
    a, b = afdsc.Controller(), afdsc.Controller()
    args = ([0.1, 0.2, 0.3], [0.1, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(a.step(*args), b.step(*(np.array(x) for x in args)))
    np.testing.assert_array_equal(a.step(*(tuple(x) for x in args)), b.step(*args))


def test_reset_forgets_the_filter():
    c = afdsc.Controller(torque_limit=1e6)
    args = ([0.01, 0.02, 0.03], [0.1, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    first = c.step(*args)
    second = c.step([0.02, 0.01, 0.03], [0.2, 0.1], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    assert not np.array_equal(first, second)
    c.reset()
    assert c.steps == 0
    np.testing.assert_array_equal(c.step(*args), first)


@pytest.mark.parametrize(
    "bad,argument",
    [
        ({"pose": [np.nan, 0.0, 0.0]}, "pose"),
        ({"pose": [0.0, 0.0]}, "pose"),
        ({"velocity": [0.0, np.inf]}, "velocity"),
        ({"ref_pose": "abc"}, "ref_pose"),
        ({"ref_velocity": [0.0, 0.0, 0.0, 0.0]}, "ref_velocity"),
        ({"ref_accel": [0.0, np.nan, 0.0]}, "ref_accel"),
    ],
)
def test_a_bad_step_raises_and_leaves_the_state_unchanged(bad, argument):
    good = dict(pose=[0.1, 0.2, 0.3], velocity=[0.1, 0.0], ref_pose=[0.0, 0.0, 0.0], ref_velocity=[0.1, 0.0, 0.0])
    c, twin = afdsc.Controller(), afdsc.Controller()
    c.step(**good)
    twin.step(**good)
    with pytest.raises(ValueError, match=argument):
        c.step(**{**good, **bad})
    assert c.steps == twin.steps
    np.testing.assert_array_equal(c.step(**good), twin.step(**good))


@pytest.mark.parametrize(
    "kwargs,argument",
    [
        ({"ts": 0.0}, "ts"),
        ({"c1": -1.0}, "c1"),
        ({"lam": (1.0, 0.0, 1.0)}, "lam"),
        ({"c2": (1.0, 2.0)}, "c2"),
        ({"c3": float("nan"), "fuzzy": None}, "c3"),
        ({"filter_time": -0.005}, "filter_time"),
        ({"torque_limit": 0.0}, "torque_limit"),
        ({"boundary_layer": -0.1}, "boundary_layer"),
        ({"heading_weight": 0.0}, "heading_weight"),
        ({"fuzzy": "paper"}, "fuzzy"),
        ({"friction_viscous": (-1.0, 0.0)}, "friction_viscous"),
    ],
)
def test_bad_parameters_name_the_argument(kwargs, argument):
    with pytest.raises(ValueError, match=argument):
        afdsc.Controller(**kwargs)


@pytest.mark.parametrize(
    "kwargs,argument",
    [
        ({"mass": 0.0}, "mass"),
        ({"inertia": -1.0}, "inertia"),
        ({"wheel_radius": float("inf")}, "wheel_radius"),
        ({"offset": 0.0}, "offset"),
    ],
)
def test_robot_rejects_non_physical_values(kwargs, argument):
    with pytest.raises(ValueError, match=argument):
        afdsc.Robot(**kwargs)


def test_fuzzy_per_axis_and_fixed_gain():
    gains = [afdsc.FuzzyGain(e_range=0.1), afdsc.FuzzyGain(preset="paper-bracketed"), afdsc.FuzzyGain(de_range=1.0)]
    c = afdsc.Controller(fuzzy=gains)
    c.step([0.01, 0.02, 0.03], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    e1, e1_dot = c.diagnostics["e1"], c.diagnostics["e1_dot"]
    expected = [g.evaluate(float(e1[i]), float(e1_dot[i])) for i, g in enumerate(gains)]
    np.testing.assert_allclose(c.diagnostics["c3"], expected, rtol=0, atol=1e-12)
    dsc = afdsc.Controller(fuzzy=None, c3=(11.0, 12.0, 13.0))
    dsc.step([0.01, 0.02, 0.03], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(dsc.diagnostics["c3"], [11.0, 12.0, 13.0])


def test_batch_equals_independent_controllers():
    n = 5
    rng = np.random.default_rng(3)
    batch = afdsc.BatchController(n, heading_weight=0.05)
    singles = [afdsc.Controller(heading_weight=0.05) for _ in range(n)]
    assert len(batch) == n
    for _ in range(200):
        poses = rng.normal(0, 0.1, (n, 3))
        vels = rng.normal(0, 0.2, (n, 2))
        refs = rng.normal(0, 0.1, (n, 3))
        ref_vels = rng.normal(0, 0.3, (n, 3))
        out = batch.step(poses, vels, refs, ref_vels)
        assert out.shape == (n, 2)
        for i in range(n):
            np.testing.assert_array_equal(out[i], singles[i].step(poses[i], vels[i], refs[i], ref_vels[i]))
    np.testing.assert_array_equal(batch.diagnostics["S"][2], singles[2].diagnostics["S"])
    assert batch.diagnostics["saturated"].shape == (n,)


def test_batch_rejects_bad_input_without_touching_any_robot():
    n = 3
    batch, twin = afdsc.BatchController(n), afdsc.BatchController(n)
    good = [np.zeros((n, 3)), np.zeros((n, 2)), np.full((n, 3), 0.01), np.zeros((n, 3))]
    batch.step(*good)
    twin.step(*good)
    bad_pose = good[0].copy()
    bad_pose[1, 2] = np.nan
    with pytest.raises(ValueError, match="poses"):
        batch.step(bad_pose, *good[1:])
    with pytest.raises(ValueError, match=r"velocities: expected shape \(3, 2\)"):
        batch.step(good[0], np.zeros((n, 3)), *good[2:])
    with pytest.raises(ValueError, match="ref_accels"):
        batch.step(*good, ref_accels=np.zeros((2, 3)))
    np.testing.assert_array_equal(batch.step(*good), twin.step(*good))
    with pytest.raises(ValueError, match="n"):
        afdsc.BatchController(0)
    with pytest.raises(TypeError, match=r"^BatchController\(\) got an unexpected keyword argument 'c7'"):
        afdsc.BatchController(n, c7=1.0)


def test_batch_takes_non_contiguous_and_integer_arrays():
    n = 4
    batch, twin = afdsc.BatchController(n), afdsc.BatchController(n)
    poses = np.zeros((n, 6))[:, ::2]  # a strided view
    out = batch.step(poses, np.zeros((n, 2), dtype=int), np.zeros((n, 3)), np.zeros((n, 3)))
    np.testing.assert_array_equal(
        out, twin.step(np.zeros((n, 3)), np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, 3)))
    )
