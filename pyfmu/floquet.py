"""Floquet analysis of the flapping hover: the periodic orbit and its monodromy matrix.

Hover is a limit cycle of the instantaneous (flapping) model, not an equilibrium.  The
Poincaré map P advances the body state over one wingbeat in free flight; its fixed point is
the periodic orbit, and its Jacobian there (the monodromy matrix, by central differences of
FMU runs) has the Floquet multipliers mu, with exponents ln(mu) f to compare with the
eigenvalues of the averaged linear model (averaging theory: equal to leading order in 1/f).
"""
from __future__ import annotations

import math

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from fmpy.fmi2 import FMU2Slave

from .averaged import COMMANDS, DISTURBANCES
from .simulate import BODY_STATES, model_description, operating_point, set_value, unzipped

# Position and heading do not feed back into the dynamics: the map acts on these.
ORBIT_STATES = ("u", "v", "w", "phi", "theta", "p", "q", "r")
KINEMATIC = COMMANDS[1:]            # the commands a controller moves (the frequency stays)


class MapError(RuntimeError):
    """A run of the one-wingbeat map was refused; the message says why."""


class WingbeatMap:
    """Runs of the FMU over whole wingbeats from phase 0: free flight at fixed commands for the
    Poincaré map here, and, for ``pyfmu.sampled``, from a given command-filter state with one
    command set for the first part of the period and another for the rest, under a held
    disturbance.  One Co-Simulation instance, re-initialized for each run (fmi2Reset)."""

    def __init__(self, fmu: str | Path, inputs: Mapping[str, float], steps_per_wingbeat: int = 512,
                 parameters: Mapping[str, float] | None = None):
        md = model_description(fmu)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.md = md
        self.inputs = dict(inputs)
        self.parameters = dict(parameters or {})
        unknown = [n for n in list(self.inputs) + list(self.parameters) if n not in self.vr]
        if unknown:
            raise MapError(f"the FMU has no variable {', '.join(unknown)}")
        self.steps = int(steps_per_wingbeat)
        self.period = 1.0 / self.inputs["frequency"]
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu),
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="sampled")
        self._fmu.instantiate()
        self.runs = 0

    def advance(self, x, f, a, b, split: float, d, duration: float, phase: float = 0.0):
        """(body states, filter states) after ``duration`` seconds from wingbeat phase ``phase``
        (a fraction of the wingbeat, default 0): body x (BODY_STATES), filter f and commands a
        then b (KINEMATIC, absolute values), a until ``split`` seconds, the disturbance d
        (DISTURBANCES) held."""
        if not 0.0 <= split <= duration:
            raise MapError(f"split = {split} s must be within [0, duration = {duration} s]")
        fmu, vr = self._fmu, self.vr
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in self.parameters.items():
            set_value(fmu, self.md, name, value)
        fmu.setInteger([vr["steps_per_wingbeat"]], [self.steps])
        body = dict(zip(BODY_STATES, x))
        if phase:
            body["wing_phase"] = 2 * math.pi * phase
        start = {**self.inputs, **dict(zip(KINEMATIC, f)), **operating_point(body)}
        fmu.setReal([vr[n] for n in start], [float(v) for v in start.values()])
        fmu.exitInitializationMode()          # the command filter starts at f
        fmu.setReal([vr[n] for n in DISTURBANCES], [float(v) for v in d])
        t = 0.0
        for command, end in ((a, split), (b, duration)):
            if end > t:
                fmu.setReal([vr[n] for n in KINEMATIC], [float(v) for v in command])
                fmu.doStep(t, end - t)
                t = end
        self.runs += 1
        names = list(BODY_STATES) + [f"{n}_filtered" for n in KINEMATIC]
        out = np.array(fmu.getReal([vr[n] for n in names]))
        return out[:len(BODY_STATES)], out[len(BODY_STATES):]

    def free_wingbeat(self, orbit_state: np.ndarray) -> np.ndarray:
        """The orbit states (ORBIT_STATES) after one wingbeat of free flight at the commands the
        map was made with, from the orbit state at phase 0 (the rest of the body states zero)."""
        x = np.zeros(len(BODY_STATES))
        x[[BODY_STATES.index(s) for s in ORBIT_STATES]] = orbit_state
        u = np.array([self.inputs[n] for n in KINEMATIC])
        x1, _ = self.advance(x, u, u, u, self.period, np.zeros(len(DISTURBANCES)), self.period)
        return x1[[BODY_STATES.index(s) for s in ORBIT_STATES]]

    def close(self):
        if self._fmu is not None:
            self._fmu.terminate()
            self._fmu.freeInstance()
            self._fmu = None


@dataclass
class FloquetResult:
    orbit_start: dict[str, float]          # body state at phase 0 on the periodic orbit
    monodromy: np.ndarray                  # d(state after a wingbeat)/d(state), ORBIT_STATES order
    multipliers: np.ndarray                # eigenvalues of the monodromy matrix
    exponents: np.ndarray                  # ln(multiplier) * f [1/s]
    period: float                          # [s]
    closure: float                         # |P(x*) - x*| relative to the orbit's state scales
    runs: int                              # FMU runs of one wingbeat used


def state_scales(length: float, f: float, names=BODY_STATES) -> np.ndarray:
    """Natural scales of the named body states: R for positions, R f for velocities, 0.01 rad,
    f/10 for rates (R the wing length [m], f the wingbeat frequency [Hz])."""
    scale = {**dict.fromkeys(("x", "y", "z"), length), **dict.fromkeys(("u", "v", "w"), length * f),
             **dict.fromkeys(("phi", "theta", "psi"), 1e-2), **dict.fromkeys(("p", "q", "r"), 0.1 * f)}
    return np.array([scale[n] for n in names])


def monodromy(step: WingbeatMap, x: np.ndarray, scales: np.ndarray, rel_step: float = 1e-5) -> np.ndarray:
    n = len(x)
    M = np.zeros((n, n))
    for j in range(n):
        h = rel_step * scales[j]
        e = np.zeros(n)
        e[j] = h
        M[:, j] = (step.free_wingbeat(x + e) - step.free_wingbeat(x - e)) / (2 * h)
    return M


def floquet(fmu: str | Path, trim_inputs: Mapping[str, float], wing_length: float, *,
            steps_per_wingbeat: int = 512, max_newton: int = 8, tol: float = 1e-11) -> FloquetResult:
    """Periodic orbit (Newton on the Poincaré map) and Floquet multipliers at a hover trim.

    trim_inputs  FMU inputs of the trim (``pyfmu.hover.trim(...).inputs``)
    wing_length  [m], for the state scales
    Computed once per FMU file version and arguments (the verification, the reports and the
    demo ask for the same orbits many times); each call gets its own copy; ``floquet.cache_clear()``
    forgets them (for timing).
    """
    p = Path(fmu)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: FMU not found (build it with `hoverfmu build`)")
    res = _floquet(str(p.resolve()), p.stat().st_mtime, tuple(sorted(trim_inputs.items())), float(wing_length),
                   int(steps_per_wingbeat), int(max_newton), float(tol))
    return dataclasses.replace(res, orbit_start=dict(res.orbit_start), monodromy=res.monodromy.copy(),
                               multipliers=res.multipliers.copy(), exponents=res.exponents.copy())


@functools.lru_cache(maxsize=32)
def _floquet(fmu: str, mtime: float, inputs: tuple, wing_length: float, steps_per_wingbeat: int, max_newton: int,
             tol: float) -> FloquetResult:
    trim_inputs = dict(inputs)
    step = WingbeatMap(fmu, trim_inputs, steps_per_wingbeat)
    try:
        f = trim_inputs["frequency"]
        scales = state_scales(wing_length, f, ORBIT_STATES)
        x = np.zeros(len(ORBIT_STATES))
        M = None
        for _ in range(max_newton):
            r = step.free_wingbeat(x) - x
            if np.max(np.abs(r) / scales) < tol:
                break
            M = monodromy(step, x, scales)
            x = x - np.linalg.solve(M - np.eye(len(x)), r)
        M = monodromy(step, x, scales)
        closure = float(np.max(np.abs(step.free_wingbeat(x) - x) / scales))
        mu = np.linalg.eigvals(M)
        order = np.argsort(-np.abs(np.log(mu.astype(complex))))
        mu = mu[order]
        return FloquetResult(orbit_start=dict(zip(ORBIT_STATES, x.tolist())), monodromy=M, multipliers=mu,
                             exponents=np.log(mu.astype(complex)) * f, period=1 / f, closure=closure,
                             runs=step.runs)
    finally:
        step.close()


floquet.cache_clear = _floquet.cache_clear
