"""The flapping hover sampled once per wingbeat: its trim and its exact linear model, from FMU runs.

The controllers read the body at phase 0 of each wingbeat and hold their commands over the
period.  The stroke-averaged model (``pyfmu.hover``) misses two things that happen within a
wingbeat and that this sampled view has:

- the body's pitch oscillation within the wingbeat depends on the stroke amplitude, so the
  amplitude the lift channel asks for moves the pitch sampled at phase 0 (the coupling that
  made the peak bound of the averaged design fail on the FMU, docs/design.md);
- its second-order lift: the periodic orbit at the averaged trim climbs (12.7 mm/s for
  Drosophila).

The map.  From the state at phase 0 -- body states x, the FMU's command-filter states f --
with the command a in effect for the first ``split`` seconds and b for the rest of the sample
period T (an integer number of wingbeats), and the disturbance d held over it:

    (x+, f+) = P(x, f, a, b, d).

A controller with delay tau = l T - m (0 <= m < T, ``design.discrete``) sees exactly this map
with a = u[k-l], b = u[k-l+1] and split = T - m (l = 0: b = u[k] over the whole period).
The filter state is set through the FMU's own initialization (the filter starts at the
commands in effect at initialization; the commands a are set right after it), so no physics
is repeated here.

The trim is the fixed point of P in which the body also comes back to where it started: the
collective stroke amplitude and the common stroke offset (as in ``pyfmu.hover.trim``) and the
eight orbit states at phase 0 such that P(x) = x and the displacement over a wingbeat is
zero (Newton, differences of FMU runs).  The linear model is P's Jacobian there (central
differences), in SI over the eight kinematic commands.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from design.discrete import delay_split

from .averaged import DISTURBANCES
from .floquet import KINEMATIC, ORBIT_STATES, WingbeatMap, state_scales
from .hover import symmetric_commands
from .simulate import BODY_STATES, model_description

class SampledError(RuntimeError):
    """No trim or no linear model of the sampled hover; the message says why."""


@dataclass
class SampledTrim:
    inputs: dict[str, float]            # FMU inputs
    states: dict[str, float]            # body state at phase 0 on the orbit (BODY_STATES)
    closure: float                      # max |P(x) - x| and displacement, in the state scales
    averaged_inputs: dict[str, float]   # the averaged trim it started from
    iterations: int


def sampled_trim(fmu: str | Path, averaged_inputs: Mapping[str, float], wing_length: float, *,
                 steps_per_wingbeat: int = 512, tol: float = 1e-10, max_newton: int = 10,
                 parameters: Mapping[str, float] | None = None) -> SampledTrim:
    """The hover trim of the flapping model (module docstring): amplitude and offset of both
    wings and the orbit's phase-0 state, from the averaged trim's inputs (its AoA and frequency
    kept).  wing_length [m] for the scales."""
    base = dict(averaged_inputs)
    amp0 = 0.5 * (base["stroke_amplitude_left"] + base["stroke_amplitude_right"])
    off0 = 0.5 * (base["stroke_offset_left"] + base["stroke_offset_right"])
    mapper = WingbeatMap(fmu, base, steps_per_wingbeat, parameters)
    T = mapper.period
    scales = state_scales(wing_length, 1 / T)
    orbit = [BODY_STATES.index(s) for s in ORBIT_STATES]
    moved = [BODY_STATES.index(s) for s in ("x", "z")]
    zero_d = np.zeros(len(DISTURBANCES))

    def residual(y):
        x = np.zeros(len(BODY_STATES))
        x[orbit] = y[:len(orbit)] * scales[orbit]
        cmd = symmetric_commands(y[-2], y[-1], base, "amplitude")
        u = np.array([cmd[n] for n in KINEMATIC])
        x1, _ = mapper.advance(x, u, u, u, T, zero_d, T)
        return np.concatenate([(x1 - x)[orbit] / scales[orbit], x1[moved] / scales[moved]])

    try:
        y = np.concatenate([np.zeros(len(orbit)), [amp0, off0]])
        steps = np.concatenate([np.full(len(orbit), 1e-5), [1e-6, 1e-6]])
        it = 0
        r = residual(y)
        while np.max(np.abs(r)) > tol:
            if it == max_newton:
                raise SampledError(f"sampled trim: Newton did not converge in {max_newton} iterations "
                                   f"(residual {np.max(np.abs(r)):.2e} of the state scales)")
            J = np.empty((len(r), len(y)))
            for j, h in enumerate(steps):
                e = np.zeros(len(y))
                e[j] = h
                J[:, j] = (residual(y + e) - residual(y - e)) / (2 * h)
            y = y - np.linalg.solve(J, r)
            if not (0 < y[-2] < math.pi and abs(y[-1]) < 0.5 * math.pi):
                raise SampledError(f"sampled trim: the amplitude {math.degrees(y[-2]):.2f} deg or the offset "
                                   f"{math.degrees(y[-1]):.2f} deg left the admissible kinematics")
            r = residual(y)
            it += 1
    finally:
        mapper.close()
    states = dict.fromkeys(BODY_STATES, 0.0)
    states.update(zip(ORBIT_STATES, (y[:len(orbit)] * scales[orbit]).tolist()))
    return SampledTrim(inputs=symmetric_commands(y[-2], y[-1], base, "amplitude"), states=states,
                       closure=float(np.max(np.abs(r))), averaged_inputs=base, iterations=it)


@dataclass
class SampledLinearModel:
    """The one-period map P linearized at a sampled trim, SI, over KINEMATIC commands:

        x+ = Phi x + Phi_lag f + Gamma_first a + Gamma_second b + Gamma_w d
        f+ = Lag f + Lag_first a + Lag_second b

    (deviations from the trim; x body states BODY_STATES, f the command-filter states, a the
    command in effect for the first ``split`` seconds, b for the rest, d disturbances)."""
    Phi: np.ndarray
    Phi_lag: np.ndarray
    Gamma_first: np.ndarray
    Gamma_second: np.ndarray
    Gamma_w: np.ndarray
    Lag: np.ndarray
    Lag_first: np.ndarray
    Lag_second: np.ndarray
    sample_time: float
    delay: float
    split: float
    trim: SampledTrim
    states: tuple[str, ...] = BODY_STATES
    inputs: tuple[str, ...] = KINEMATIC
    disturbances: tuple[str, ...] = DISTURBANCES
    runs: int = 0
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The plain form that ``design.plant.DiscretePlant.from_dict`` reads."""
        keys = ("Phi", "Phi_lag", "Gamma_first", "Gamma_second", "Gamma_w", "Lag", "Lag_first", "Lag_second")
        return {**{k: getattr(self, k).tolist() for k in keys},
                "sample_time": self.sample_time, "delay": self.delay, "split": self.split,
                "states": list(self.states), "inputs": list(self.inputs), "disturbances": list(self.disturbances),
                "trim": {"inputs": dict(self.trim.inputs), "states": dict(self.trim.states)},
                "input_time_constant": self.info.get("input_time_constant", 0.0),
                "source": "FMU, one-period map linearized at the sampled trim (pyfmu.sampled)"}


def sampled_linear_model(fmu: str | Path, trim: SampledTrim, wing_length: float, mass: float, gravity: float,
                         sample_time: float | None = None, delay: float = 0.0, *, steps_per_wingbeat: int = 512,
                         parameters: Mapping[str, float] | None = None, phase: float = 0.0) -> SampledLinearModel:
    """P linearized at ``trim`` by central differences of FMU runs.

    sample_time  [s], an integer number of wingbeats (default one: 1/frequency)
    delay        [s], the controller's sensing-plus-actuation delay
    wing_length, mass, gravity  [m, kg, m/s2]: the scales of the steps
    phase        the wingbeat phase of the samples (a fraction of the wingbeat, default 0): the
                 map from the orbit's state at that phase (the phase-0 orbit state flown
                 phase x 1/frequency at the trim commands) over one period, the commands
                 laid out after the samples as at phase 0"""
    freq = trim.inputs["frequency"]
    T = 1 / freq if sample_time is None else float(sample_time)
    beats = T * freq
    if not (T > 0 and abs(beats - round(beats)) < 1e-9 and round(beats) >= 1):
        raise SampledError(f"sample_time = {T} s must be a whole number of wingbeats (1/f = {1 / freq} s): the map "
                           "samples the body at one wingbeat phase")
    try:
        l, m = delay_split(T, delay)         # the controller's layout (design.discrete)
    except ValueError as exc:
        raise SampledError(f"sampled linear model: {exc}") from None
    split = T - m if l else 0.0              # u[k-l] holds over [0, split), u[k-l+1] after it
    filter_tau = {v.name: v.start for v in model_description(fmu).modelVariables}["command_time_constant"]
    filter_tau = float((parameters or {}).get("command_time_constant", filter_tau))
    if not 0.0 <= phase < 1.0:
        raise SampledError(f"phase = {phase} must be in [0, 1) (a fraction of the wingbeat)")
    mapper = WingbeatMap(fmu, trim.inputs, steps_per_wingbeat, parameters)
    try:
        x0 = np.array([trim.states[s] for s in BODY_STATES])
        u0 = np.array([trim.inputs[n] for n in KINEMATIC])
        d0 = np.zeros(len(DISTURBANCES))
        if phase:
            x0 = mapper.advance(x0, u0, u0, u0, phase / freq, d0, phase / freq)[0]
        weight = mass * gravity
        parts = [("x", x0, 1e-5 * state_scales(wing_length, freq)), ("f", u0, np.full(len(u0), 1e-5)),
                 ("a", u0, np.full(len(u0), 1e-5)), ("b", u0, np.full(len(u0), 1e-5)),
                 ("d", d0, 1e-5 * weight * np.array([1, 1, 1, wing_length, wing_length, wing_length]))]
        columns = {}
        for key, base, steps in parts:
            cols_x, cols_f = [], []
            for j, h in enumerate(steps):
                out = []
                for sign in (1, -1):
                    args = {"x": x0, "f": u0, "a": u0, "b": u0, "d": d0}
                    v = base.copy()
                    v[j] += sign * h
                    args[key] = v
                    out.append(mapper.advance(args["x"], args["f"], args["a"], args["b"], split, args["d"], T, phase))
                cols_x.append((out[0][0] - out[1][0]) / (2 * h))
                cols_f.append((out[0][1] - out[1][1]) / (2 * h))
            columns[key] = (np.array(cols_x).T, np.array(cols_f).T)
        runs = mapper.runs
    finally:
        mapper.close()
    if not np.all(np.isfinite([c for pair in columns.values() for m in pair for c in m.ravel()])):
        raise SampledError("sampled linear model: non-finite differences (the FMU runs diverged)")
    return SampledLinearModel(Phi=columns["x"][0], Phi_lag=columns["f"][0], Gamma_first=columns["a"][0],
                              Gamma_second=columns["b"][0], Gamma_w=columns["d"][0], Lag=columns["f"][1],
                              Lag_first=columns["a"][1], Lag_second=columns["b"][1], sample_time=T,
                              delay=float(delay), split=split, trim=trim, runs=runs,
                              info={"whole_periods": l, "input_time_constant": filter_tau, "phase": float(phase),
                                    "phase_state": dict(zip(BODY_STATES, x0.tolist()))})
