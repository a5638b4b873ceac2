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


# The split of the unsteady terms' effect into a part proportional to the state (a change of the
# stability and control derivatives: multiplicative, parametric uncertainty of the plant) and an
# additive remainder (the trim bias and what the derivative change leaves over the envelope).
# The derivative change is measured at trim by central differences at a tenth of the envelope's
# steps (small enough for the slope at trim, large against the stroke average's round-off).
SPLIT_STATES = ("u", "v", "w", "p", "q", "r")
SPLIT_STATE_STEP = {"u": 0.02, "v": 0.02, "w": 0.02, "p": 2.5, "q": 2.5, "r": 2.5}     # [m/s, rad/s]
SPLIT_CONTROL_FRACTION = 0.1      # of each virtual control's range (design.lqr.CONTROL_RANGE)


def split_coordinates(trim_inputs: Mapping[str, float], points) -> np.ndarray:
    """Per point (label, body states, commands), its deviation from trim in the coordinates of
    the split: the body velocities and rates (SPLIT_STATES) and the virtual controls
    (``design.mixer.VIRTUAL``, recovered from the commands by the mixer's pseudo-inverse)."""
    from design.mixer import mixer_matrix
    inputs = list(trim_inputs)
    pinv = np.linalg.pinv(mixer_matrix(inputs))
    base = np.array([float(trim_inputs[n]) for n in inputs])
    rows = []
    for _, body, cmd in points:
        dv = pinv @ (np.array([float(cmd[n]) for n in inputs]) - base)
        rows.append(np.concatenate([[float(body.get(s, 0.0)) for s in SPLIT_STATES], dv]))
    return np.array(rows)


def derivative_points(trim_inputs: Mapping[str, float]) -> list[tuple[str, dict, dict]]:
    """The central-difference points of the split: each of SPLIT_STATES and each virtual control
    to either side of trim by its step (plus first, then minus)."""
    from design.lqr import CONTROL_RANGE
    from design.mixer import VIRTUAL, mixer_matrix
    base = {k: float(v) for k, v in trim_inputs.items()}
    inputs = list(base)
    M = mixer_matrix(inputs)
    points = []
    for name in SPLIT_STATES:
        for sign in (1, -1):
            points.append((f"d{name} {sign:+d}", {name: sign * SPLIT_STATE_STEP[name]}, dict(base)))
    for j, control in enumerate(VIRTUAL):
        for sign in (1, -1):
            step = sign * SPLIT_CONTROL_FRACTION * CONTROL_RANGE[control]
            points.append((f"d{control} {sign:+d}", {}, {n: base[n] + M[i, j] * step for i, n in enumerate(inputs)}))
    return points


def split_differences(differences: np.ndarray, coordinates: np.ndarray, derivative_differences: np.ndarray,
                      derivative_coordinates: np.ndarray) -> dict:
    """The split of load differences (augmented minus quasi-steady, rows of points, columns of
    LOAD_NAMES; the first row at trim) into the trim bias, the part proportional to the deviation
    from trim and the additive remainder:

        d(x) = bias + J x + remainder(x),    bias = d(0),   J the slope of d at trim,

    J by central differences from ``derivative_differences`` at ``derivative_coordinates``
    (pairs of rows, plus then minus, one coordinate moved per pair).  Returns {"bias" (loads),
    "J" (loads x coordinates), "proportional", "remainder", "additive" = bias + remainder
    (per point)}.  A difference that is affine in x leaves a zero remainder."""
    d = np.asarray(differences, float)
    x = np.asarray(coordinates, float)
    dd = np.asarray(derivative_differences, float)
    dx = np.asarray(derivative_coordinates, float)
    if dd.shape[0] != 2 * x.shape[1] or dx.shape != (dd.shape[0], x.shape[1]):
        raise ValueError(f"split: {dd.shape[0]} derivative points for {x.shape[1]} coordinates (need plus and minus each)")
    if np.any(x[0]):
        raise ValueError("split: the first point must be the trim")
    J = np.zeros((d.shape[1], x.shape[1]))
    for k in range(x.shape[1]):
        plus, minus = dd[2 * k], dd[2 * k + 1]
        h = dx[2 * k, k] - dx[2 * k + 1, k]
        if not h > 0 or np.any(np.delete(dx[2 * k], k)) or np.any(np.delete(dx[2 * k + 1], k)):
            raise ValueError(f"split: derivative pair {k} does not move coordinate {k} alone, plus then minus")
        J[:, k] = (plus - minus) / h
    bias = d[0].copy()
    proportional = x @ J.T
    remainder = d - bias - proportional
    return {"bias": bias, "J": J, "proportional": proportional, "remainder": remainder, "additive": bias + remainder}


def unsteady_split(fmu: str | Path, trim_inputs: Mapping[str, float], gain_sets: list[dict]) -> dict:
    """The unsteady terms' effect split (``split_differences``) over ``wide_envelope``, measured
    on the FMU's stroke-averaged loads with all terms on at each of ``gain_sets`` ({FMU parameter:
    value}; {} the FMU's defaults) against the quasi-steady model.  Returns, per gain set, the
    bias, the derivative change J (loads x (SPLIT_STATES + VIRTUAL)), the quasi-steady J0 and the
    largest |additive|, |remainder| and |difference| over the envelope; and over all gain sets
    their maxima: "additive_bound" (the disturbance the designs take with the derivative change
    as parametric uncertainty), "remainder_bound" (without the bias), "total_bound" (the whole
    difference as one additive bound, ``wide_disturbance_bound``), "bias_largest" [N, N m]."""
    points = wide_envelope(trim_inputs)
    dpoints = derivative_points(trim_inputs)
    x, dx = split_coordinates(trim_inputs, points), split_coordinates(trim_inputs, dpoints)
    everything = points + dpoints
    with AveragedModel(fmu) as model:
        qs = np.array([model.aero_loads(body, cmd) for _, body, cmd in everything])
    J0 = split_differences(qs[:len(points)], x, qs[len(points):], dx)["J"]
    per_set = []
    for gains in gain_sets:
        with AveragedModel(fmu, {**{t: True for t in TERMS}, **gains}) as model:
            aug = np.array([model.aero_loads(body, cmd) for _, body, cmd in everything])
        d = aug - qs
        sp = split_differences(d[:len(points)], x, d[len(points):], dx)
        per_set.append({"gains": dict(gains), "bias": sp["bias"], "J": sp["J"],
                        "additive": np.abs(sp["additive"]).max(axis=0), "remainder": np.abs(sp["remainder"]).max(axis=0),
                        "total": np.abs(d[:len(points)]).max(axis=0),
                        "additive_worst_point": [points[int(i)][0] for i in np.abs(sp["additive"]).argmax(axis=0)]})
    top = {key: np.max([s[key] for s in per_set], axis=0) for key in ("additive", "remainder", "total")}
    bias = np.max([np.abs(s["bias"]) for s in per_set], axis=0)
    return {"per_gain_set": per_set, "J0": J0, "coordinates": list(SPLIT_STATES) + _virtual_names(),
            "additive_bound": top["additive"], "remainder_bound": top["remainder"], "total_bound": top["total"],
            "bias_largest": bias, "envelope_points": len(points), "derivative_points": len(dpoints),
            "gain_sets": len(gain_sets)}


def _virtual_names() -> list[str]:
    from design.mixer import VIRTUAL
    return list(VIRTUAL)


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
