"""The Co-Simulation time-step error, as the benchmarks and docs/model.md ("Integration") state it.

A run's body state after ``WINGBEATS`` wingbeats is compared with the same FMU's at
``REFERENCE_STEPS`` steps per wingbeat (same blade elements, so only the time step differs):

    e_i = |x_i(t*) - x_ref,i(t*)| / max(max_{t <= t*} |x_ref,i(t)|, floor_i),   e = max_i e_i,

t* the first 1 ms output time after ``WINGBEATS`` periods, the floors per unit (``FLOORS``)
counting a motion that small as zero.  ``STARTS`` are the initial body states the benchmarks
use: ``bench`` is bench/bench_fmu.py's; the others are rest, a larger pitch, and the bench's
start with lateral motions added (sideslip; roll and yaw), whose small ranges make their
relative errors the largest.
"""
from __future__ import annotations

import math

import numpy as np

from .simulate import BODY_STATES, STATE_UNITS

#: Error floors per unit: a motion this small counts as "zero" in the relative error.
FLOORS = {"m": 1e-6, "m/s": 1e-5, "rad": 1e-5, "rad/s": 1e-3}
OUTPUT_INTERVAL = 1e-3          # [s] communication / output step of the runs
WINGBEATS = 20                  # the state error is taken after this many wingbeats
REFERENCE_STEPS = 4096          # steps_per_wingbeat of the converged reference run
#: bench/bench_fmu.py's start: a small forward velocity [m/s] and pitch rate [rad/s]
PERTURBATION = {"u_start": 0.01, "q_start": 2.0}
#: Initial body states (FMU *_start parameters [m/s, rad/s]): the benchmark's, then it with
#: other motions added (or, for "rest", removed).
STARTS = {
    "bench": dict(PERTURBATION),
    "rest": dict(u_start=0.0, q_start=0.0),
    "sideslip": dict(PERTURBATION, v_start=0.01, p_start=2.0),
    "pitch5": dict(u_start=0.02, q_start=5.0),
    "roll-yaw": dict(PERTURBATION, w_start=-0.01, p_start=-3.0, r_start=1.0),
}


def error_sample(frequency: float) -> int:
    """Index k of t* = k OUTPUT_INTERVAL, the first output time at or after WINGBEATS periods."""
    return math.ceil(WINGBEATS / frequency / OUTPUT_INTERVAL - 1e-9)


def error_scale(ref: np.ndarray, k: int) -> np.ndarray:
    """Per-state scale of the relative error: max over samples 0..k of |x_ref,i|, at least
    the unit's floor.  ref: (K, 12) body trajectory in BODY_STATES order."""
    floors = np.array([FLOORS[STATE_UNITS[n]] for n in BODY_STATES])
    return np.maximum(np.abs(ref[:k + 1]).max(axis=0), floors)


def relative_errors(test: np.ndarray, ref: np.ndarray, k: int) -> np.ndarray:
    """e_i at sample k (module docstring).  test, ref: (K, 12) body trajectories."""
    return np.abs(test[k] - ref[k]) / error_scale(ref, k)


def relative_errors_over_time(test: np.ndarray, ref: np.ndarray, k: int) -> np.ndarray:
    """max over samples 0..k of |x_i - x_ref,i| (same scale as e_i), per state."""
    return (np.abs(test[:k + 1] - ref[:k + 1]) / error_scale(ref, k)).max(axis=0)


def body_run(fmu, values: dict, stop_time: float) -> np.ndarray:
    """The (K, 12) body states of one fmpy.simulate_fmu Co-Simulation run with these start
    values, output every OUTPUT_INTERVAL."""
    from fmpy import simulate_fmu
    res = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop_time, output_interval=OUTPUT_INTERVAL,
                       start_values=values, output=list(BODY_STATES))
    return np.column_stack([res[n] for n in BODY_STATES])


def step_errors(fmu, species, start: dict, steps: list[int], n_blade_elements: int | None = None) -> list[np.ndarray]:
    """e_i (12,) after WINGBEATS wingbeats at each steps_per_wingbeat of ``steps``, from the
    start ``start`` (FMU *_start values), against REFERENCE_STEPS; the FMU's default
    n_blade_elements unless given."""
    k = error_sample(species.frequency)
    stop = k * OUTPUT_INTERVAL
    extra = {} if n_blade_elements is None else {"n_blade_elements": n_blade_elements}

    def run(n):
        return body_run(fmu, {**species.fmu_start_values(), **start, **extra, "steps_per_wingbeat": n}, stop)
    ref = run(REFERENCE_STEPS)
    return [relative_errors(run(n), ref, k) for n in steps]
