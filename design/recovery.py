"""The one recovery criterion: when is a perturbed hover back, and when has it been lost.

Used by ``design.verify`` (and its CLI), the report and the Monte Carlo campaign, so that a
"recovered" means the same everywhere: all three attitude angles back within 2 deg of the
reference and all three body velocities within 0.02 m/s, staying there to the end of the run,
and no tumble on the way.

The input is the sampled deviations from the reference (the orbit at the sampling phase),
in SI units (rad, m/s), keyed by the names of ``pyfmu.simulate.BODY_STATES``.  Angle
deviations may carry the +-180 deg wrap of the Euler angles (a roll through 180 deg jumps by
360 deg): they are wrapped to (-180, 180] deg before any comparison, and the tumble test uses
the tilt of the body's z axis, which is free of the wrap and of the Euler angles' flip at
90 deg of pitch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

ANGLE_BAND = math.radians(2.0)      # rad
VELOCITY_BAND = 0.02                # m/s
TUMBLE_ANGLE = math.radians(90.0)   # rad: tilt of the body z axis from its reference direction
# rad: how far a run that starts beyond TUMBLE_ANGLE (roll 100 deg) may tilt further before it
# counts as a tumble: room for the wingbeats before the first command arrives (the LQR's roll
# 100 deg grows by 0.04 deg in its first wingbeat and then recovers)
TUMBLE_MARGIN = math.radians(5.0)
# controller periods a run is judged over, by default: verify, the campaign and the demo alike
# (one sample with the nominal values in the campaign is then verify's run)
DEFAULT_WINGBEATS = 120

ANGLES = ("phi", "theta", "psi")
VELOCITIES = ("u", "v", "w")
WORDS = {"phi": "roll", "theta": "pitch", "psi": "yaw", "u": "u", "v": "v", "w": "w"}


@dataclass(frozen=True)
class Recovery:
    recovered: bool      # phi, theta, psi within ANGLE_BAND AND u, v, w within VELOCITY_BAND from settle_time to the end, and no tumble
    settle_time: float   # s from the start of the run; math.inf when not recovered
    tumbled: bool        # the tilt from the hover passed 90 deg (see tilt_deviation), beyond where the run started
    reason: str          # "" when recovered, else in words
    settle_times: dict = field(default_factory=dict)   # {state: s} per state (math.inf: outside at the end)
    tumble_time: float = math.inf                       # s: first sample of the tumble; inf without
    peak_tilt: float = 0.0                              # rad: largest tilt from the hover over the run


def wrap_angle(a):
    """Angle(s) wrapped to (-pi, pi] [rad]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def tilt_deviation(phi, theta):
    """Tilt [rad, 0..pi] of the body z axis away from its reference direction, for roll and pitch
    deviations phi, theta [rad] (ZYX Euler angles: cos tilt = cos phi cos theta).  It is blind to
    yaw, to the 360 deg wrap of roll, and to the ZYX flip past 90 deg of pitch (theta turns back
    while phi and psi jump by 180 deg)."""
    c = np.cos(np.asarray(phi, dtype=float)) * np.cos(np.asarray(theta, dtype=float))
    return np.arccos(np.clip(c, -1.0, 1.0))


def _ms(t: float) -> str:
    return f"{t * 1e3:.0f} ms"


def assess(time, states, *, angle_band: float = ANGLE_BAND, velocity_band: float = VELOCITY_BAND,
           tumble_angle: float = TUMBLE_ANGLE, tumble_margin: float = TUMBLE_MARGIN, hold: float = 0.0) -> Recovery:
    """Judge one run.

    time: sample times [s], increasing; states: {body state: deviation array} [rad, m/s] with at
    least phi, theta, psi, u, v, w (the names of ``pyfmu.simulate.BODY_STATES``), each as long
    as time.  hold [s]: how long the run must stay inside after settling (default 0: from the
    settle sample to the last sample).

    settle_time is the first sample after the last one at which any of the six is outside its
    band (0 when never outside).  A tumble is a sample at which the tilt of the body from the
    hover (``tilt_deviation``) exceeds tumble_angle and also exceeds the tilt at the start by
    more than tumble_margin, or exceeds tumble_angle after having been within it (a roll of
    100 deg that recovers is no tumble; one that grows past 105 deg, or swings through to the
    other side past 90 deg, is).  A non-finite
    sample counts as outside every band.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError("assess: time must be a non-empty one-dimensional array")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("assess: time must be finite and increasing")
    missing = [s for s in ANGLES + VELOCITIES if s not in states]
    if missing:
        raise ValueError(f"assess: states lack {', '.join(missing)}")
    y = {}
    for s in ANGLES + VELOCITIES:
        a = np.asarray(states[s], dtype=float)
        if a.shape != t.shape:
            raise ValueError(f"assess: state '{s}' has {a.size} samples, time {t.size}")
        y[s] = wrap_angle(a) if s in ANGLES else a

    settle_times = {}
    last_outside = -1
    for s in ANGLES + VELOCITIES:
        band = angle_band if s in ANGLES else velocity_band
        outside = np.nonzero(~(np.abs(y[s]) <= band))[0]          # NaN counts as outside
        if not len(outside):
            settle_times[s] = 0.0
        elif outside[-1] + 1 < t.size:
            settle_times[s] = float(t[outside[-1] + 1])
        else:
            settle_times[s] = math.inf
        if len(outside):
            last_outside = max(last_outside, int(outside[-1]))

    tilt = tilt_deviation(y["phi"], y["theta"])
    finite_tilt = np.where(np.isfinite(tilt), tilt, 0.0)
    beyond = finite_tilt > tumble_angle
    been_within = np.maximum.accumulate(~beyond)
    tumbling = beyond & ((finite_tilt > finite_tilt[0] + tumble_margin) | been_within)
    tumbled = bool(np.any(tumbling))
    tumble_time = float(t[np.argmax(tumbling)]) if tumbled else math.inf
    peak_tilt = float(np.max(finite_tilt))

    settle = 0.0 if last_outside < 0 else (float(t[last_outside + 1]) if last_outside + 1 < t.size else math.inf)
    if settle < math.inf and t[-1] - settle < hold:
        settle = math.inf
    recovered = not tumbled and settle < math.inf

    if recovered:
        reason = ""
    elif tumbled:
        k = int(np.argmax(tumbling))
        # the axis that carried the tilt, read a sample before it passed: past 90 deg of pitch the
        # ZYX angles flip (roll and yaw jump by 180 deg, pitch turns back), which would name roll
        j = k - 1 if k > 0 else k
        axis = "roll" if abs(y["phi"][j]) >= abs(y["theta"][j]) else "pitch"
        reason = (f"tumbled: {axis} passed {math.degrees(tumble_angle):.0f} deg at {_ms(tumble_time)} "
                  f"(tilt {math.degrees(finite_tilt[k]):.0f} deg)")
    else:
        out = [s for s in ANGLES + VELOCITIES if settle_times[s] == math.inf]
        if not np.all([np.all(np.isfinite(y[s])) for s in out]):
            bad = [s for s in ANGLES + VELOCITIES if not np.all(np.isfinite(y[s]))]
            reason = f"non-finite {', '.join(bad)}"
        elif out:
            angles = [WORDS[s] for s in out if s in ANGLES]
            vels = [WORDS[s] for s in out if s in VELOCITIES]
            parts = []
            if angles:
                parts.append(f"{math.degrees(angle_band):g} deg of {' and '.join(angles)}")
            if vels:
                parts.append(f"{velocity_band:g} m/s in {' and '.join(vels)}")
            reason = f"not back within {', '.join(parts)} by the end"
        else:
            reason = f"back only {_ms(t[-1] - float(t[last_outside + 1]))} before the end (hold {_ms(hold)})"
    return Recovery(recovered=recovered, settle_time=settle if recovered else math.inf, tumbled=tumbled,
                    reason=reason, settle_times=settle_times, tumble_time=tumble_time, peak_tilt=peak_tilt)
