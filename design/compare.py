"""The continuous LQR as it would be delivered beside the discrete delay-aware LQR.

A continuous design knows neither the zero-order hold of a once-per-wingbeat controller nor the
sensing-plus-actuation delay.  Delivered as it is, its gain K is applied to each sample and the
command held for a period, reaching the wings after the delay: ``sampled``.  Its closed loop
on the exact discrete model (hold, input lag, delay; ``design.scaled``) and on the flapping
FMU is set beside that of the discrete LQR designed on that model (``continuous_vs_discrete_lqr``).
"""
from __future__ import annotations

import dataclasses

from .controller import StateFeedback
from .lmitools import spectral_radius
from .lqr import DEFAULT_EFFORT, lqr
from .plant import Plant
from .scaled import closed_loop_on_delayed_model


def sampled(controller: StateFeedback, sample_time: float, delay: float) -> StateFeedback:
    """The continuous state feedback v = -K (x - x_trim) run once per sample_time [s], each
    command held over a period and reaching the wings after delay [s]; the same gains, no
    internal states (the continuous design has none to propagate)."""
    if controller.sample_time is not None:
        raise ValueError(f"sampled: the controller is already discrete (sample_time {controller.sample_time} s)")
    if controller.n_internal:
        raise ValueError("sampled: a continuous controller with internal states is not a static gain")
    if not sample_time > 0 or not delay >= 0:
        raise ValueError(f"sampled: sample_time = {sample_time} s must be > 0 and delay = {delay} s >= 0")
    return dataclasses.replace(controller, design=f"{controller.design} (continuous, sampled)",
                               sample_time=sample_time, delay=delay,
                               certificate={"note": "continuous design run sampled with a delay it was not designed for: "
                                                    "no certificate on the sampled loop",
                                            "continuous_certificate": controller.certificate})


def spectral_radius_on_delayed_model(controller, plant: Plant) -> float:
    """Spectral radius of the closed loop of a discrete controller on the exact delayed model."""
    return spectral_radius(closed_loop_on_delayed_model(controller, plant))


def continuous_vs_discrete_lqr(plant: Plant, sample_time: float, delay: float, effort: float = DEFAULT_EFFORT,
                               fmu=None, reference=None, scenarios=("pitch40",), wingbeats: int = 120) -> dict:
    """{"continuous, sampled" | "discrete, delay-aware": {"controller", "spectral_radius",
    "scenarios": {name: metrics of the perturbed state, with "clipped"}}}: the continuous LQR
    (``lqr(plant, None)``) delivered as it is, and the discrete LQR designed with the hold, the
    lag and the delay, both with the same weights.  The FMU runs (design.verify, SCENARIOS) only
    if fmu and reference (the periodic orbit, ``orbit_reference``) are given."""
    from .verify import SCENARIOS, simulate_closed_loop
    designs = {"continuous, sampled": sampled(lqr(plant, None, effort=effort), sample_time, delay),
               "discrete, delay-aware": lqr(plant, sample_time, delay, effort=effort)}
    out = {}
    for label, ctrl in designs.items():
        row = {"controller": ctrl, "spectral_radius": spectral_radius_on_delayed_model(ctrl, plant), "scenarios": {}}
        if fmu is not None and reference is not None:
            for name in scenarios:
                run = simulate_closed_loop(ctrl, fmu, reference, SCENARIOS[name], wingbeats=wingbeats, name=name)
                key = next(iter(SCENARIOS[name]))
                row["scenarios"][name] = {**run.metrics[key], "clipped": run.metrics["clipped"]}
        out[label] = row
    return out
