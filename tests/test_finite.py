"""Finite in, finite out: every finite input to the controller, the batch, the fuzzy gain and the plant gives
finite outputs (torques within the limit) or one ValueError naming the argument's component and the bound it
broke, and a rejected call leaves the state as it was. Property tests over the whole range of doubles (up to
±1.8e308, subnormals, signed zeros, mixed signs)."""

import math
import re

import numpy as np
import pytest
from helpers import CORE_PLANT as PLANT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import afdsc
from afdsc import _core

#: any finite double, or (more often) one a robot could produce
EXTREME = st.floats(allow_nan=False, allow_infinity=False)
ORDINARY = st.floats(min_value=-3.0, max_value=3.0)
VALUE = st.one_of(ORDINARY, ORDINARY, ORDINARY, EXTREME)
REJECTION = re.compile(r"^\w+\[\d+(, \d+)?\]: (\|.+\| must be ≤ \S+ \S+, got \S+|.+ must be a finite number, got \S+)$")
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PRESETS = ["v2", "tuned", "paper"]


def vectors(k):
    return st.lists(VALUE, min_size=k, max_size=k)


def warmed(preset):
    """A controller a few steps into a run, so that the estimator's state is not the initial one."""
    c = afdsc.Controller(preset=preset)
    for k in range(5):
        c.step([0.05 + 0.001 * k, -0.05, 0.05], [0.1, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.2], [0.0, 0.0, 0.0])
    return c


@pytest.mark.parametrize("preset", PRESETS)
@SETTINGS
@given(pose=vectors(3), velocity=vectors(2), ref_pose=vectors(3), ref_velocity=vectors(3), ref_accel=vectors(3))
def test_controller_step_is_finite_or_one_clear_error(preset, pose, velocity, ref_pose, ref_velocity, ref_accel):
    c, twin = warmed(preset), warmed(preset)
    try:
        tau = c.step(pose, velocity, ref_pose, ref_velocity, ref_accel)
    except ValueError as error:
        assert REJECTION.match(str(error)), str(error)
        assert c.steps == twin.steps
        np.testing.assert_array_equal(c.diagnostics["e1"], twin.diagnostics["e1"])
        probe = ([0.01, 0.0, 0.0], [0.1, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
        np.testing.assert_array_equal(c.step(*probe), twin.step(*probe))
    else:
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= 10.0), (tau, pose, velocity)


@SETTINGS
@given(rows=st.lists(st.tuples(vectors(3), vectors(2), vectors(3), vectors(3)), min_size=1, max_size=6))
def test_batch_step_is_finite_or_one_clear_error(rows):
    n = len(rows)
    poses, velocities, refs, rates = (np.array([r[j] for r in rows], dtype=float) for j in range(4))
    batch, twin = _core.BatchController(n, preset="v2"), _core.BatchController(n, preset="v2")
    warm = (np.full((n, 3), 0.01), np.zeros((n, 2)), np.zeros((n, 3)), np.ones((n, 3)))
    batch.step(*warm)
    twin.step(*warm)
    try:
        out = batch.step(poses, velocities, refs, rates)
    except ValueError as error:
        assert REJECTION.match(str(error)), str(error)
        np.testing.assert_array_equal(batch.step(*warm), twin.step(*warm))
    else:
        assert out.shape == (n, 2) and np.all(np.isfinite(out)) and np.all(np.abs(out) <= 10.0)


def test_the_issues_extreme_batch_gives_no_non_finite_torque():
    """The reproduction of the issue: random states, 1 % of the values extreme (up to ±1e300). Every call
    either gives finite torques or names the first value out of bounds; none gives a NaN."""
    rng = np.random.default_rng(14)
    n = 10_000
    batch = _core.BatchController(n, preset="v2")
    non_finite = rejected = 0
    for _ in range(20):
        arrays = [rng.normal(0.0, 1.0, (n, k)) for k in (3, 2, 3, 3)]
        for a in arrays:
            mask = rng.random(a.shape) < 0.01
            a[mask] = rng.choice([-1.0, 1.0], mask.sum()) * 10.0 ** rng.uniform(0, 300, mask.sum())
        try:
            out = batch.step(*arrays)
        except ValueError as error:
            rejected += 1
            assert REJECTION.match(str(error)), str(error)
        else:
            non_finite += int(np.sum(~np.isfinite(out)))
        clean = [np.clip(a, -50.0, 50.0) for a in arrays]
        non_finite += int(np.sum(~np.isfinite(batch.step(*clean))))
    assert non_finite == 0 and rejected == 20


@SETTINGS
@given(e=EXTREME, de=EXTREME)
def test_fuzzy_gain_is_finite_for_every_finite_input(e, de):
    for gain in (afdsc.FuzzyGain(), afdsc.FuzzyGain(e_range=1e-9, de_range=1e6)):
        c3 = gain.evaluate(e, de)
        assert 20.0 <= c3 <= 40.0
        assert np.all(np.isfinite(gain.evaluate(np.array([e, -e]), np.array([de, de]))))


def test_fuzzy_universes_and_outputs_are_bounded():
    with pytest.raises(ValueError, match=r"e_range: must be a number in \[1e-9, 1e6\], got 1e300"):
        afdsc.FuzzyGain(e_range=1e300)
    with pytest.raises(ValueError, match="outputs"):
        afdsc.FuzzyGain(outputs=[1e300, 0, 0, 0, 0])


@pytest.mark.parametrize("contract", ["v1", "v2"])
@SETTINGS
@given(torques=st.lists(vectors(2), min_size=2, max_size=2), disturbance=st.lists(vectors(2), min_size=2, max_size=2))
def test_plant_step_is_finite_or_one_clear_error(contract, torques, disturbance):
    plant = _core.Plant(np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 2.0]]), contract=contract, **PLANT)
    plant.step([[3.0, 2.0], [1.0, -1.0]], 1e-3)
    before = plant.states.copy()
    try:
        plant.step(np.array(torques), 1e-3, np.array(disturbance))
    except ValueError as error:
        assert REJECTION.match(str(error)), str(error)
        np.testing.assert_array_equal(plant.states, before)
    else:
        assert np.all(np.isfinite(plant.states))


def test_named_bounds_in_the_messages():
    c = afdsc.Controller(preset="v2")
    with pytest.raises(ValueError, match=r"^pose\[0\]: \|x\| must be ≤ 1e6 m, got 1e300$"):
        c.step([1e300, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^velocity\[0\]: \|v\| must be ≤ 1e4 m/s, got -1e5$"):
        c.step([0.0, 0.0, 0.0], [-1e5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^ref_accel\[2\]: θ̈ must be a finite number, got NaN$"):
        c.step([0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, math.nan])
    batch = _core.BatchController(2)
    with pytest.raises(ValueError, match=r"^ref_velocities\[1, 2\]: \|θ̇\| must be ≤ 1e3 rad/s, got 5e3$"):
        batch.step(np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 3)), [[0, 0, 0], [0, 0, 5e3]])
    plant = _core.Plant(np.zeros((1, 3)), **PLANT)
    with pytest.raises(ValueError, match=r"^disturbance\[0, 1\]: \|δ\| must be ≤ 1e3 N·m, got 1e9$"):
        plant.step([[0.0, 0.0]], 1e-3, [[0.0, 1e9]])
    with pytest.raises(ValueError, match=r"^states\[0, 0\]: \|X\| must be ≤ 1e6 m, got 1e20$"):
        plant.set_states(np.full((1, 10), 1e20))
    with pytest.raises(ValueError, match=r"^mass: must be a number in \[1e-3, 1e6\]"):
        afdsc.Robot(mass=1e9)
