"""Hover analysis on the FMU: trim, stroke-averaged derivatives, linear model, modes.

Every number comes from the FMU through :class:`pyfmu.averaged.AveragedModel` (Model Exchange
calls at frozen states, averaged over the wingbeat).  Plain functions and plain objects:
NumPy arrays with their names alongside, python-control state-space models on request.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from .averaged import BODY_STATES, COMMANDS, DISTURBANCES, AveragedModel
from .simulate import STATE_UNITS as SIMULATE_UNITS

STATE_UNITS = tuple(SIMULATE_UNITS[s] for s in BODY_STATES)
INPUT_UNITS = {"frequency": "Hz", "dist_force_x": "N", "dist_force_y": "N", "dist_force_z": "N",
               "dist_torque_x": "N.m", "dist_torque_y": "N.m", "dist_torque_z": "N.m"}
LONGITUDINAL = ("u", "w", "q", "theta")
LATERAL = ("v", "p", "r", "phi")


class TrimError(RuntimeError):
    """No hover trim inside the admissible kinematics; the message says which limit binds."""


@dataclass
class Trim:
    """A hover trim: the FMU inputs, the body state, and what is left of the balance."""
    inputs: dict[str, float]
    states: dict[str, float]
    residuals: dict[str, float]          # stroke-averaged accelerations at trim [m/s2, rad/s2]
    free: tuple[str, ...]                # the kinematic variables that were solved for


def symmetric_commands(weight_value: float, offset: float, base: Mapping[str, float],
                       weight_by: str) -> dict[str, float]:
    """The commands of base with both wings at weight_value (amplitude, or AoA of both
    half-strokes with weight_by="aoa") and both stroke offsets at offset [rad]."""
    cmd = dict(base)
    for side in ("left", "right"):
        if weight_by == "aoa":
            cmd[f"aoa_down_{side}"] = weight_value
            cmd[f"aoa_up_{side}"] = weight_value
        else:
            cmd[f"stroke_amplitude_{side}"] = weight_value
        cmd[f"stroke_offset_{side}"] = offset
    return cmd


WEIGHT_BY = {"amplitude": ("stroke amplitude (both wings)", 0.0, math.pi),
             "aoa": ("AoA (down = up stroke, both wings)", math.radians(0.5), math.radians(89.5))}


def trim(model: AveragedModel, commands: Mapping[str, float] | None = None, weight_by: str = "amplitude",
         tol: float = 1e-9) -> Trim:
    """Symmetric hover trim with the body at rest and level: the collective stroke amplitude
    (``weight_by="amplitude"``, the default, as flies do) or one AoA for both half-strokes
    (``"aoa"``) supports the weight, one stroke offset for both wings balances pitch.  SciPy
    least squares within the admissible kinematics (amplitude in [0, 180] deg, AoA in
    [0.5, 89.5] deg, offset in [-90, 90] deg).

    commands   the other kinematic commands (frequency, AoA or amplitude); default the FMU's starts
    tol        admissible residual, relative to g (linear) and g / wing_length (angular)
    """
    if weight_by not in WEIGHT_BY:
        raise ValueError(f"weight_by must be one of {', '.join(WEIGHT_BY)}, got {weight_by!r}")
    label, w_lo, w_hi = WEIGHT_BY[weight_by]
    base = {**model.default_commands(), **(commands or {})}
    g = model.parameters["gravity"]
    length = model.parameters["wing_length"]
    rest = np.zeros(12)
    scale = np.array([g, g, g, g / length, g / length, g / length])

    def balance(x):
        f = model.rhs(rest, symmetric_commands(x[0], x[1], base, weight_by))
        return f[3:6], f[9:12]

    def residual(x):
        lin, ang = balance(x)
        return np.array([lin[2] / g, ang[1] / (g / length)])

    lo, hi = np.array([w_lo, -0.5 * math.pi]), np.array([w_hi, 0.5 * math.pi])
    # AoA: start low, for the usual low-AoA solution (lift also balances on the far side of the
    # C_L maximum, at a high AoA and drag)
    first = (math.radians(20.0) if weight_by == "aoa"
             else 0.5 * (base["stroke_amplitude_left"] + base["stroke_amplitude_right"]))
    x0 = np.clip([first, 0.5 * (base["stroke_offset_left"] + base["stroke_offset_right"])], lo, hi)
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale=[0.1, 0.1], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    lin, ang = balance(sol.x)
    res = dict(zip(("du", "dv", "dw", "dp", "dq", "dr"), np.concatenate([lin, ang])))
    worst = np.max(np.abs(np.concatenate([lin, ang]) / scale))
    if worst > tol:
        at = [name for name, val, a, b in zip((label, "stroke offset"), sol.x, lo, hi)
              if abs(val - a) < 1e-9 or abs(val - b) < 1e-9]
        raise TrimError(
            f"no hover trim within the admissible kinematics: best {label} {math.degrees(sol.x[0]):.2f} deg, "
            f"offset {math.degrees(sol.x[1]):.2f} deg leave a vertical acceleration of {lin[2]:+.4g} m/s2 and a "
            f"pitch acceleration of {ang[1]:+.4g} rad/s2"
            + (f"; the {' and '.join(at)} limit binds" if at else
               "; the lift cannot reach the weight (try the other trim variable, or a higher frequency)"))
    return Trim(inputs=symmetric_commands(sol.x[0], sol.x[1], base, weight_by), states=dict.fromkeys(BODY_STATES, 0.0),
                residuals=res, free=(label, "stroke offset (both wings)"))


def _steps(model: AveragedModel) -> np.ndarray:
    """Central-difference steps per body state: 1e-3 of the natural scales (R, R f, f)."""
    R, f = model.parameters["wing_length"], model.parameters["frequency"]
    return np.array([1e-3 * R] * 3 + [1e-3 * R * f] * 3 + [1e-4] * 3 + [1e-3 * f] * 3)


def _input_steps(model: AveragedModel, names: Sequence[str]) -> np.ndarray:
    m, g, R = model.parameters["mass"], model.parameters["gravity"], model.parameters["wing_length"]
    out = []
    for n in names:
        if n == "frequency":
            out.append(1e-4 * model.parameters["frequency"])
        elif n.startswith("dist_force"):
            out.append(1e-3 * m * g)
        elif n.startswith("dist_torque"):
            out.append(1e-3 * m * g * R)
        else:
            out.append(1e-4)  # rad
    return np.array(out)


@dataclass
class LinearModel:
    """The 12-state linear hover model dx/dt = A x + B u + Bw d about a trim (SI units).

    The kinematic inputs reach the wings through the FMU's first-order command filter of time
    constant ``input_time_constant`` (B acts on the filtered commands); the averaged
    derivatives hold for settled commands."""
    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    states: tuple[str, ...] = BODY_STATES
    inputs: tuple[str, ...] = COMMANDS
    disturbances: tuple[str, ...] = DISTURBANCES
    trim: Trim | None = None
    state_units: tuple[str, ...] = STATE_UNITS
    input_time_constant: float = 0.0     # [s] the FMU's command filter (command_time_constant)

    def subsystem(self, names: Sequence[str]) -> np.ndarray:
        idx = [self.states.index(n) for n in names]
        return self.A[np.ix_(idx, idx)]

    def to_statespace(self):
        """python-control StateSpace with the inputs and disturbances as inputs, full state out."""
        import control
        B = np.hstack([self.B, self.Bw])
        return control.ss(self.A, B, np.eye(12), np.zeros((12, B.shape[1])),
                          states=list(self.states), inputs=list(self.inputs + self.disturbances),
                          outputs=list(self.states), name="InsectHover-hover")

    def to_dict(self) -> dict:
        return {"states": list(self.states), "state_units": list(self.state_units),
                "inputs": list(self.inputs), "input_units": [INPUT_UNITS.get(n, "rad") for n in self.inputs],
                "disturbances": list(self.disturbances),
                "A": self.A.tolist(), "B": self.B.tolist(), "Bw": self.Bw.tolist(),
                "input_time_constant": self.input_time_constant,
                "trim": {"inputs": self.trim.inputs, "states": self.trim.states} if self.trim else None}


def linearize(model: AveragedModel, trim_point: Trim, step_scale: float = 1.0) -> LinearModel:
    """Central differences of the averaged right-hand side at the trim.

    step_scale multiplies the default steps (1e-3 of R, R f, f; 1e-4 rad; 1e-4 of f) so that
    their convergence can be checked."""
    x0 = np.array([trim_point.states[n] for n in BODY_STATES])
    cmd0 = dict(trim_point.inputs)
    hs = _steps(model) * step_scale
    A = np.zeros((12, 12))
    for j, h in enumerate(hs):
        e = np.zeros(12)
        e[j] = h
        A[:, j] = (model.rhs(x0 + e, cmd0) - model.rhs(x0 - e, cmd0)) / (2 * h)
    B = np.zeros((12, len(COMMANDS)))
    for j, (name, h) in enumerate(zip(COMMANDS, _input_steps(model, COMMANDS) * step_scale)):
        plus, minus = dict(cmd0), dict(cmd0)
        plus[name] += h
        minus[name] -= h
        B[:, j] = (model.rhs(x0, plus) - model.rhs(x0, minus)) / (2 * h)
    Bw = np.zeros((12, len(DISTURBANCES)))
    for j, (name, h) in enumerate(zip(DISTURBANCES, _input_steps(model, DISTURBANCES))):
        Bw[:, j] = (model.rhs(x0, cmd0, {name: h}) - model.rhs(x0, cmd0, {name: -h})) / (2 * h)
    return LinearModel(A=A, B=B, Bw=Bw, trim=trim_point, input_time_constant=model.get("command_time_constant"))


@dataclass
class Mode:
    """One eigenvalue (or complex pair) of a subsystem, with what it means."""
    name: str
    eigenvalue: complex                  # [1/s]
    eigenvector: dict[str, complex]      # physical units, largest component of magnitude 1
    phase_deg: dict[str, float]          # phase of each state relative to the largest [deg]
    time_constant: float | None          # 1/|Re| [s]
    period: float | None                 # 2 pi / |Im| [s]
    time_to_double_or_half: float        # ln 2 / |Re| [s]: doubles if unstable, halves if stable

    @property
    def unstable(self) -> bool:
        return self.eigenvalue.real > 0


def modes(lin: LinearModel, names: Sequence[str]) -> list[Mode]:
    """Eigen-analysis of the subsystem of the named states; complex pairs are one mode.

    Names: "oscillatory (unstable|stable)", and the real modes by speed, "fast subsidence"
    then "slow subsidence" (and "intermediate subsidence" in between, "divergence" if > 0)."""
    w, v = np.linalg.eig(lin.subsystem(names))
    picked = []
    for k in np.argsort(-np.abs(w)):
        if w[k].imag < -1e-12 * abs(w[k]):
            continue  # the conjugate stands for the pair
        picked.append(k)
    real = [k for k in picked if abs(w[k].imag) <= 1e-12 * abs(w[k])]
    out = []
    for k in picked:
        lam = complex(w[k])
        vec = v[:, k] / v[np.argmax(np.abs(v[:, k])), k]
        if k in real:
            if lam.real > 0:
                name = "divergence"
            elif real.index(k) == 0:
                name = "fast subsidence"
            elif real.index(k) == len(real) - 1:
                name = "slow subsidence"
            else:
                name = "intermediate subsidence"
        else:
            name = "oscillatory (unstable)" if lam.real > 0 else "oscillatory (stable)"
        out.append(Mode(
            name=name, eigenvalue=lam,
            eigenvector={n: complex(c) for n, c in zip(names, vec)},
            phase_deg={n: float(np.degrees(np.angle(c))) for n, c in zip(names, vec)},
            time_constant=1 / abs(lam.real) if lam.real != 0 else None,
            period=2 * math.pi / abs(lam.imag) if abs(lam.imag) > 0 and k not in real else None,
            time_to_double_or_half=math.log(2) / abs(lam.real) if lam.real != 0 else math.inf))
    return out


# ---------------------------------------------------------------- derivative table

FORCE_STATES = ("u", "v", "w", "p", "q", "r")
LOADS = ("X", "Y", "Z", "L", "M", "N")


def load_derivatives(lin: LinearModel, mass: float, inertia: np.ndarray) -> dict[str, float]:
    """Dimensional stability derivatives of the stroke-averaged aerodynamic loads at hover,
    e.g. "X_u" [N/(m/s)], "M_q" [N m/(rad/s)], "N_v" [N m/(m/s)]: the force rows are m times
    the rows of A, the torque rows J times them (at hover the rigid-body terms are second order)."""
    idx = [lin.states.index(n) for n in FORCE_STATES]
    force = mass * lin.A[np.ix_(idx[:3], idx)]
    torque = inertia @ lin.A[np.ix_(idx[3:], idx)]
    rows = np.vstack([force, torque])
    return {f"{L}_{s}": float(rows[i, j]) for i, L in enumerate(LOADS) for j, s in enumerate(FORCE_STATES)}


def control_derivatives(lin: LinearModel, mass: float, inertia: np.ndarray) -> dict[str, dict[str, float]]:
    """d(X, Y, Z, L, M, N)/d(input) for every FMU input and the usual combinations:
    collective / differential amplitude, offset and AoA (differential = right minus left, half
    each: u_right = c + d/2, u_left = c - d/2)."""
    idx = [lin.states.index(n) for n in FORCE_STATES]
    rows = np.vstack([mass * lin.B[idx[:3], :], inertia @ lin.B[idx[3:], :]])
    out = {name: dict(zip(LOADS, rows[:, j].tolist())) for j, name in enumerate(lin.inputs)}
    col = {n: rows[:, lin.inputs.index(n)] for n in lin.inputs}
    for quantity in ("stroke_amplitude", "stroke_offset"):
        left, right = col[f"{quantity}_left"], col[f"{quantity}_right"]
        out[f"collective_{quantity}"] = dict(zip(LOADS, (left + right).tolist()))
        out[f"differential_{quantity}"] = dict(zip(LOADS, (0.5 * (right - left)).tolist()))
    aoa_l = col["aoa_down_left"] + col["aoa_up_left"]
    aoa_r = col["aoa_down_right"] + col["aoa_up_right"]
    out["collective_aoa"] = dict(zip(LOADS, (aoa_l + aoa_r).tolist()))
    out["differential_aoa"] = dict(zip(LOADS, (0.5 * (aoa_r - aoa_l)).tolist()))
    return out


def inertia_matrix(model: AveragedModel) -> np.ndarray:
    p = model.parameters
    return np.array([[p["Ixx"], 0, -p["Ixz"]], [0, p["Iyy"], 0], [-p["Ixz"], 0, p["Izz"]]])


def nondimensional(derivatives: Mapping[str, float], mass: float, gravity: float, length: float,
                   frequency: float, amplitude: float) -> dict[str, float]:
    """Non-dimensional derivatives: forces by m g, torques by m g R, velocities by the mean
    wingtip speed U = 2 Phi R f, angular rates by the wingbeat frequency f."""
    U = 2 * amplitude * length * frequency
    out = {}
    for key, value in derivatives.items():
        load, state = key.split("_")
        load_scale = mass * gravity * (length if load in "LMN" else 1.0)
        state_scale = U if state in "uvw" else frequency
        out[key] = value * state_scale / load_scale
    return out
