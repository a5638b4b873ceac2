"""The neglected unsteady aerodynamics, measured: how far the stroke-averaged loads of the
augmented FMU (rotational circulation, added mass, the wake-capture proxy: Boolean parameters,
off by default) are from the quasi-steady ones over the operating envelope around hover.

The largest difference on each force and torque axis is the disturbance bound the robust
designs in ``design/`` take; the pitch, roll and yaw counter-torque slopes of both models
test the paper's finding that the quasi-steady model underestimates the pitch FCT.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from .averaged import AveragedModel

TERMS = ("rotational_circulation", "added_mass", "wake_capture")
LOAD_NAMES = ("dist_force_x", "dist_force_y", "dist_force_z", "dist_torque_x", "dist_torque_y", "dist_torque_z")

# The operating envelope: trim, then each body velocity, body rate and virtual control moved
# to either side, one at a time: the velocities by the verification's velocity perturbations,
# the rates by those of a 40 deg correction in about 30 ms, the virtual controls (the mixer's)
# by the design's control ranges.
VELOCITY_STEP = 0.2                  # [m/s]
RATE_STEP = 25.0                     # [rad/s]


def envelope(trim_inputs: Mapping[str, float]) -> list[tuple[str, dict, dict]]:
    """[(label, body states, commands)]: trim and the one-at-a-time perturbations around it."""
    from design.lqr import CONTROL_RANGE
    from design.mixer import VIRTUAL, mixer_matrix

    base = {k: float(v) for k, v in trim_inputs.items()}
    points = [("trim", {}, dict(base))]
    for name in ("u", "v", "w"):
        for sign in (-1, 1):
            points.append((f"{name} {sign * VELOCITY_STEP:+g} m/s", {name: sign * VELOCITY_STEP}, dict(base)))
    for name in ("p", "q", "r"):
        for sign in (-1, 1):
            points.append((f"{name} {sign * RATE_STEP:+g} rad/s", {name: sign * RATE_STEP}, dict(base)))
    inputs = list(base)
    M = mixer_matrix(inputs)
    for j, control in enumerate(VIRTUAL):
        for sign in (-1, 1):
            step = sign * CONTROL_RANGE[control]
            cmd = {name: base[name] + M[i, j] * step for i, name in enumerate(inputs)}
            points.append((f"{control} {math.degrees(step):+.0f} deg", {}, cmd))
    return points


# The envelope the verification scenarios reach: the body rates of the pitch 40 deg and roll
# 100 deg recoveries (about 64 and 107 rad/s) and a yaw rate beyond the yaw 30 deg one's, at
# half and all of each.  The attitude itself does not enter: in still air the stroke-averaged
# aerodynamic loads in body axes depend on the body's velocity and rates and on the commands,
# not on its orientation (gravity is no aerodynamic load); the angles enter through the rates.
WIDE_RATES = {"p": 110.0, "q": 65.0, "r": 40.0}       # [rad/s]


def wide_envelope(trim_inputs: Mapping[str, float]) -> list[tuple[str, dict, dict]]:
    """``envelope`` with the rates of WIDE_RATES added, at half and all of each, both signs."""
    points = list(envelope(trim_inputs))
    for name, top in WIDE_RATES.items():
        for fraction in (0.5, 1.0):
            for sign in (-1, 1):
                rate = sign * fraction * top
                points.append((f"{name} {rate:+g} rad/s", {name: rate}, dict(trim_inputs)))
    return points


def gain_corners(ranges: Mapping[str, tuple[float, float]]) -> list[dict]:
    """The corners of the declared ranges of the unsteady terms' gains ({name: (low, high)})."""
    import itertools
    names = list(ranges)
    return [dict(zip(names, corner)) for corner in itertools.product(*(ranges[n] for n in names))]


def wide_disturbance_bound(fmu: str | Path, trim_inputs: Mapping[str, float],
                           gain_ranges: Mapping[str, tuple[float, float]]) -> dict:
    """The largest |all unsteady terms minus quasi-steady| stroke-averaged load [N, N m] over
    ``wide_envelope`` and over the corners of the gains' declared ranges (and their nominal
    values): {"bound", "at_trim_largest", "worst": {load: (point, gains)}}.  The part at trim
    (a bias the trim of the augmented model would remove) is reported apart."""
    points = wide_envelope(trim_inputs)
    qs = np.array([0.0])
    with AveragedModel(fmu) as model:
        qs = np.array([model.aero_loads(body, cmd) for _, body, cmd in points])
    best = np.zeros(len(LOAD_NAMES))
    at_trim = np.zeros(len(LOAD_NAMES))
    worst = {}
    for gains in [{}] + gain_corners(gain_ranges):
        with AveragedModel(fmu, {**{t: True for t in TERMS}, **gains}) as model:
            aug = np.array([model.aero_loads(body, cmd) for _, body, cmd in points])
        d = np.abs(aug - qs)
        at_trim = np.maximum(at_trim, d[0])
        for k, name in enumerate(LOAD_NAMES):
            j = int(np.argmax(d[:, k]))
            if d[j, k] > best[k]:
                best[k] = d[j, k]
                worst[name] = (points[j][0], dict(gains) or "nominal gains")
    return {"bound": dict(zip(LOAD_NAMES, best.tolist())), "at_trim_largest": dict(zip(LOAD_NAMES, at_trim.tolist())),
            "worst": worst, "envelope_points": len(points), "gain_sets": 1 + len(gain_corners(gain_ranges))}


def envelope_loads(fmu: str | Path, trim_inputs: Mapping[str, float], terms=(),
                   parameters: Mapping[str, float] | None = None) -> np.ndarray:
    """The stroke-averaged aerodynamic loads (``AveragedModel.aero_loads``) at every envelope
    point (rows, in envelope order) with the given unsteady terms on [N, N m]."""
    unknown = [t for t in terms if t not in TERMS]
    if unknown:
        raise ValueError(f"unknown unsteady term(s) {unknown}; known: {', '.join(TERMS)}")
    with AveragedModel(fmu, {**{t: True for t in terms}, **(parameters or {})}) as model:
        return np.array([model.aero_loads(body, commands) for _, body, commands in envelope(trim_inputs)])


def load_differences(fmu: str | Path, trim_inputs: Mapping[str, float], terms=TERMS,
                     parameters: Mapping[str, float] | None = None,
                     quasi_steady: np.ndarray | None = None) -> list[dict]:
    """Per envelope point, the augmented minus the quasi-steady stroke-averaged loads [N, N m]
    (quasi_steady: the quasi-steady :func:`envelope_loads`, if already at hand)."""
    qs = envelope_loads(fmu, trim_inputs, (), parameters) if quasi_steady is None else quasi_steady
    aug = envelope_loads(fmu, trim_inputs, terms, parameters)
    return [{"point": label, **dict(zip(LOAD_NAMES, d.tolist()))}
            for (label, _, _), d in zip(envelope(trim_inputs), aug - qs)]


def disturbance_bound(differences: list[dict]) -> dict[str, float]:
    """{dist_* input: the largest |difference| over the envelope} [N, N m]."""
    return {name: float(max(abs(row[name]) for row in differences)) for name in LOAD_NAMES}


def counter_torque_slopes(fmu: str | Path, trim_inputs: Mapping[str, float], terms=(),
                          rate: float = 10.0, parameters: Mapping[str, float] | None = None) -> dict[str, float]:
    """Stroke-averaged roll, pitch and yaw counter-torque slopes dL/dp, dM/dq, dN/dr [N m s]
    at trim, central differences at +-rate [rad/s], with the given unsteady terms on (and
    parameters, e.g. hinge_height 0 for the robotic wing, which turns about its root)."""
    with AveragedModel(fmu, {**{t: True for t in terms}, **(parameters or {})}) as model:
        out = {}
        for axis, k in (("p", 3), ("q", 4), ("r", 5)):
            plus = model.aero_loads({axis: rate}, trim_inputs)[k]
            minus = model.aero_loads({axis: -rate}, trim_inputs)[k]
            out[{"p": "L_p", "q": "M_q", "r": "N_r"}[axis]] = float((plus - minus) / (2 * rate))
        return out
