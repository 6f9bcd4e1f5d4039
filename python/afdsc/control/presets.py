"""Named gain sets of every controller the project compares (AFDSC, DSC, SMC, Kanayama): the paper's,
the hand-set start points of tuning, ``default`` (what ``afdsc.Controller()`` ships, and DSC as the same
with its fuzzy system off), and the tuned ones stored in ``tuned_gains.json`` (contract v1: ``tuned``,
``tuned-w1``), ``tuned_gains_v2.json`` (contract v2: ``tuned-v2``) and ``tuned_gains_v3.json`` (contract v3:
``tuned-v3``); and the JSON form of
``afdsc.Controller``'s keyword arguments that tuning writes.

An AFDSC/DSC gain set may name the core preset its unnamed keywords come from (``"preset": "v2"``: the law
on the estimator's state); one that names none is a contract-v1 set and builds on preset ``v1``, so that
changing the core's default does not change any v1 figure.
"""

from __future__ import annotations

import copy
import json
import os
from typing import Any, Dict, Mapping, Optional

import afdsc

KINDS = ("afdsc", "dsc", "smc", "kanayama")


TUNED_GAINS_PATH = os.path.join(os.path.dirname(__file__), "tuned_gains.json")
#: The gains tuned under contract v2 (variant ``tuned-v2``), kept apart so that each file names one contract.
TUNED_GAINS_V2_PATH = os.path.join(os.path.dirname(__file__), "tuned_gains_v2.json")
#: The gains tuned under contract v3 (variant ``tuned-v3``).
TUNED_GAINS_V3_PATH = os.path.join(os.path.dirname(__file__), "tuned_gains_v3.json")


_PAPER_AFDSC = {
    "c1": [10.0, 10.0, 10.0],
    "lam": [10.0, 10.0, 10.0],
    "c2": [0.5, 0.5, 0.5],
    "filter_time": 0.005,
    "heading_weight": 1.0,
    "boundary_layer": 0.0,
    "feedforward": False,
    "fuzzy": {"preset": "paper", "e_range": 0.05, "de_range": 0.5, "scale": 1.0},
}


#: The paper's own gains (w_θ = 1, no reference acceleration: the printed law). DSC's fixed c3 = 30 is
#: the fuzzy system's output at zero error.
PAPER_GAINS: Dict[str, dict] = {
    "afdsc": dict(_PAPER_AFDSC),
    "dsc": dict(_PAPER_AFDSC, fuzzy=None, c3=[30.0, 30.0, 30.0]),
}


#: The fuzzy system of the core's preset v2: the paper's rule table on universes of 0.1 m and 0.5 m/s with
#: the outputs scaled by 1.5 (c3 from 30 to 60, 45 on the surface). ``tests/test_contract_v2_sim.py`` keeps
#: :data:`V2_EXPLICIT` equal to ``afdsc.Controller(preset="v2")``.
V2_FUZZY = {"preset": "paper", "e_range": 0.1, "de_range": 0.5, "scale": 1.5}
#: c3 of the v2 fuzzy system at zero error and zero rate (the DSC that compares with it).
V2_SURFACE_C3 = 45.0

#: What ``afdsc.Controller()`` runs (the core's preset v2), with q̈_d passed as the study passes it.
DEFAULT_GAINS: Dict[str, dict] = {
    "afdsc": {"preset": "v2", "feedforward": True},
    "dsc": {"preset": "v2", "feedforward": True, "fuzzy": None, "c3": [V2_SURFACE_C3] * 3},
}

#: Variant "v3": the core's preset v3 (v2's law behind the traction bound, the grip estimate and the reference
#: governor), and the same with c3 fixed for DSC.
V3_GAINS: Dict[str, dict] = {
    "afdsc": {"preset": "v3", "feedforward": True},
    "dsc": {"preset": "v3", "feedforward": True, "fuzzy": None, "c3": [V2_SURFACE_C3] * 3},
}

#: Variant "v3-terrain": the core's preset v3-terrain (preset v3 with c3 scheduled on the slip and the grip
#: use instead of the tracking error), so that a study can set it beside "v3". AFDSC only: without its fuzzy
#: system it is DSC under "v3".
V3_TERRAIN_GAINS: Dict[str, dict] = {"afdsc": {"preset": "v3-terrain", "feedforward": True}}

#: The variants that are one of the core's presets: what each is, its gains per kind, and the variant to name
#: for a kind it has none for.
_CORE_VARIANTS: Dict[str, "tuple[str, Dict[str, dict], str]"] = {
    "default": ("afdsc.Controller()", DEFAULT_GAINS, "tuned-v2"),
    "v3": ("the core's preset v3", V3_GAINS, "tuned-v2"),
    "v3-terrain": ("the core's preset v3-terrain", V3_TERRAIN_GAINS, "v3"),
}


def _v2_explicit(preset: str = "v2") -> dict:
    """A core preset's law gains written out (the start point of tuning under v2, and under v3 with preset
    v3, whose fuzzy system is v2's; the preset keeps the rest: estimator, traction bound, governor)."""
    config = afdsc.Controller(preset=preset).config
    gains = {"preset": preset, "feedforward": True, "fuzzy": dict(V2_FUZZY)}
    for key in ("c1", "lam", "c2", "filter_time", "heading_weight", "boundary_layer"):
        gains[key] = copy.deepcopy(config[key])
    # the estimator's pose gain and assumed odometry noise are tuned with the law's; the rest stay the preset's
    estimator = config["estimator"]
    gains["estimator"] = {k: copy.deepcopy(estimator[k]) for k in ("pose_gain", "odometry_noise")}
    return gains


#: Hand-set starting points of the tuning (and the gains used before any tuning ran).
START_GAINS: Dict[str, dict] = {
    "afdsc": dict(_PAPER_AFDSC, heading_weight=0.01, feedforward=True),
    "dsc": dict(_PAPER_AFDSC, heading_weight=0.01, feedforward=True, fuzzy=None, c3=[30.0, 30.0, 30.0]),
    "smc": {
        "lam": [10.0, 10.0, 10.0],
        "k": [0.5, 0.5, 0.5],
        "K": [30.0, 30.0, 30.0],
        "boundary_layer": 0.01,
        "heading_weight": 0.01,
    },
    "kanayama": {"kx": 10.0, "ky": 100.0, "ktheta": 20.0, "kv": 50.0, "kw": 50.0},
}


#: Hand-set v2 starts of the baselines, each the best of a few manual tries under v2 (seeds 100-102, 10 s,
#: the tuner's objective J with the 0.3 N·m bound): SMC is its v1-tuned law with the reaching and
#: proportional gains softened (k 3.5 → 0.5, K 143 → 30 and 2.9 → 3; J = 2.40, chattering 0.26); Kanayama is
#: its v1 start (J = 3.53, chattering 0.22), its v1-tuned gains giving J = 7.6 even softened. Both with a
#: 5 ms velocity filter. (Their v1-tuned gains as they are lose the wheels' grip under v2.)
_V2_BASELINE_STARTS: Dict[str, dict] = {
    "smc": {
        "lam": [11.868183201806053, 11.868183201806053, 2.5006460494013094],
        "k": [0.5, 0.5, 0.5],
        "K": [30.0, 30.0, 3.0],
        "boundary_layer": 0.05,
        "heading_weight": 0.0005,
        "velocity_filter": 0.005,
    },
    "kanayama": dict(START_GAINS["kanayama"], velocity_filter=0.005),
}


def v2_start_gains(kind: str) -> dict:
    """The starting point of tuning under contract v2: AFDSC the core's preset v2 (v1's tuned law gains with
    a softer reaching law, wider universes and the estimator), DSC the same with c3 fixed at the fuzzy
    surface value, SMC and Kanayama the hand-set starts above, with a first-order low-pass on the measured
    velocity (``velocity_filter``), the smoothing a builder gives a law that has no estimator."""
    if kind == "afdsc":
        return _v2_explicit()
    if kind == "dsc":
        return dict(_v2_explicit(), fuzzy=None, c3=[V2_SURFACE_C3] * 3)
    if kind in _V2_BASELINE_STARTS:
        return copy.deepcopy(_V2_BASELINE_STARTS[kind])
    raise ValueError(f"controller: expected one of {KINDS}, got {kind!r}")


def v3_start_gains(kind: str) -> dict:
    """The starting point of tuning under contract v3: AFDSC the core's preset v3 (v2's law behind the
    traction bound, the grip estimate and the reference governor, its estimator fusing the IMU), DSC the same
    with c3 fixed at the fuzzy surface value; SMC and Kanayama their v2 starts (they have no traction bound:
    under v3 the tuning can only soften them)."""
    if kind == "afdsc":
        return _v2_explicit("v3")
    if kind == "dsc":
        return dict(_v2_explicit("v3"), fuzzy=None, c3=[V2_SURFACE_C3] * 3)
    return v2_start_gains(kind)


#: The gain set a contract's runs use unless told: v1's tuned sets; under v2 the shipped default for AFDSC
#: and DSC (``afdsc.Controller()``, and the same with c3 fixed) and the v2-tuned sets of the baselines; under
#: v3 the core's preset v3 for AFDSC and DSC and the v3-tuned sets of the baselines.
DEFAULT_VARIANTS = {
    "v1": {kind: "tuned" for kind in KINDS},
    "v2": {"afdsc": "default", "dsc": "default", "smc": "tuned-v2", "kanayama": "tuned-v2"},
    # v3: the core's preset v3 (DSC: with c3 fixed, the fuzzy system's counterpart) and the baselines tuned under v3
    "v3": {"afdsc": "v3", "dsc": "v3", "smc": "tuned-v3", "kanayama": "tuned-v3"},
}


def default_variant(kind: str, contract: str = "v1") -> str:
    """The variant a run of ``kind`` under ``contract`` uses when none is named."""
    if kind not in KINDS:
        raise ValueError(f"controller: expected one of {KINDS}, got {kind!r}")
    try:
        return DEFAULT_VARIANTS[contract][kind]
    except KeyError:
        raise ValueError(f"contract: expected one of {sorted(DEFAULT_VARIANTS)}, got {contract!r}") from None


def tuned_gains(path: Optional[str] = None) -> Dict[str, dict]:
    """The tuned gains per variant name ("tuned", "tuned-w1", "tuned-v2", "tuned-v3") and kind, from ``path``
    or from the stored files; empty when no tuning was saved."""
    variants: Dict[str, dict] = {}
    for one in [path] if path is not None else [TUNED_GAINS_PATH, TUNED_GAINS_V2_PATH, TUNED_GAINS_V3_PATH]:
        if os.path.exists(one):
            with open(one, encoding="utf-8") as handle:
                for name, kinds in json.load(handle).get("variants", {}).items():
                    variants.setdefault(name, {}).update(kinds)
    return variants


def gains_for(kind: str, variant: str) -> dict:
    """Gains of a controller kind under a named variant: "paper", "start", "start-v2", "start-v3", "default", "v3",
    "v3-terrain" (afdsc), or a tuned variant."""
    if kind not in KINDS:
        raise ValueError(f"controller: expected one of {KINDS}, got {kind!r}")
    if variant == "paper":
        if kind not in PAPER_GAINS:
            raise ValueError(f"variant: the paper gives no gains for {kind!r}; use 'tuned' or 'start'")
        return PAPER_GAINS[kind]
    if variant == "start":
        return START_GAINS[kind]
    if variant == "start-v2":
        return v2_start_gains(kind)
    if variant == "start-v3":
        return v3_start_gains(kind)
    if variant in _CORE_VARIANTS:
        what, gains, instead = _CORE_VARIANTS[variant]
        if kind not in gains:
            raise ValueError(f"variant: {variant!r} is {what} ({', '.join(gains)}), not {kind!r}; use {instead!r}")
        return gains[kind]
    table = tuned_gains()
    if variant not in table or kind not in table[variant]:
        known = ["paper", "start", "start-v2", "start-v3"] + [
            name for name, (_, gains, _) in _CORE_VARIANTS.items() if kind in gains
        ]
        known += sorted(v for v in table if kind in table[v])
        raise ValueError(f"variant: no {variant!r} gains for {kind!r}; known: {known}")
    return table[variant][kind]["gains"]


def controller_kwargs(kind: str, gains: Mapping[str, Any]) -> dict:
    """JSON keyword arguments of ``afdsc.Controller`` for AFDSC/DSC gains (the fuzzy system as a mapping of
    FuzzyGain's arguments; ``feedforward`` is the loop's choice to pass q̈_d, not a controller argument). A
    gain set that names no ``preset`` is a contract-v1 set: preset ``v1`` under it."""
    kwargs = {k: copy.deepcopy(v) for k, v in gains.items() if k not in ("fuzzy", "feedforward")}
    if "preset" not in kwargs:
        kwargs["preset"] = "v1"
        kwargs.setdefault("boundary_layer", 0.0)  # a v1 gain set without one is the paper's sgn(S)
    fuzzy = gains.get("fuzzy")
    if kind == "afdsc":
        if "fuzzy" not in gains and gains.get("preset") not in (None, "v1", "tuned"):
            return kwargs  # the preset's own fuzzy system
        if fuzzy is None:
            raise ValueError("gains: afdsc needs a 'fuzzy' entry (use the dsc controller for fixed c3)")
        scale = float(fuzzy.get("scale", 1.0))
        kwargs["fuzzy"] = {
            "preset": fuzzy.get("preset", "paper"),
            "e_range": fuzzy["e_range"],
            "de_range": fuzzy["de_range"],
            # the paper's output constants VS…VB (the core's), scaled
            "outputs": [float(o) * scale for o in afdsc.FuzzyGain().outputs],
        }
    else:
        kwargs["fuzzy"] = None
    return kwargs


def controller_from_json(kwargs: Mapping[str, Any], **extra):
    """``afdsc.Controller`` from :func:`controller_kwargs`' JSON (``extra``: e.g. ts, torque_limit, robot)."""
    import afdsc

    # Controller takes the fuzzy gain as a mapping of FuzzyGain's arguments, so the JSON goes straight in
    return afdsc.Controller(**{**kwargs, **extra})


def wheel_grip_torque(robot) -> float:
    """μ N_w r: the torque a driven wheel of a nominal ``afdsc.Robot`` transmits before it slides, with
    the core's traction model (μ, the driven wheels' share of the weight, g)."""
    traction = afdsc.Controller(traction=True).config["traction"]
    load = traction["load_fraction"] / 2 * robot.mass * traction["gravity"]
    return traction["mu"] * load * robot.wheel_radius


__all__ = [
    "DEFAULT_GAINS",
    "DEFAULT_VARIANTS",
    "KINDS",
    "PAPER_GAINS",
    "START_GAINS",
    "TUNED_GAINS_PATH",
    "TUNED_GAINS_V2_PATH",
    "TUNED_GAINS_V3_PATH",
    "V2_FUZZY",
    "V2_SURFACE_C3",
    "V3_GAINS",
    "controller_from_json",
    "controller_kwargs",
    "default_variant",
    "gains_for",
    "tuned_gains",
    "v2_start_gains",
    "v3_start_gains",
    "wheel_grip_torque",
]
