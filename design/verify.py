"""Closed-loop verification of a controller on the nonlinear flapping FMU.

The FMU flaps at full resolution (its own Runge-Kutta steps) in an FMPy co-simulation loop; the controller
samples the body state once per controller period, at the same wingbeat phase each time, and
its command reaches the wings exactly after its delay (a communication step ends there).
Deviations are taken from the periodic orbit at that phase (``pyfmu.floquet``), which is
what a once-per-wingbeat sample of a hovering flapper sees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi2 import FMU2Slave

from pyfmu.simulate import BODY_STATES, model_description, operating_point, set_value, unzipped

from .controller import OutputFeedback, StateFeedback
from .mixer import clip
from .recovery import ANGLE_BAND, Recovery, assess, wrap_angle

SUBSTEPS = 16
SCENARIOS = {
    "pitch40": {"theta": math.radians(40)},
    "roll100": {"phi": math.radians(100)},
    "roll30": {"phi": math.radians(30)},
    "yaw30": {"psi": math.radians(30)},
    "forward": {"u": 0.2},
    "sideways": {"v": 0.2},
}
BAND_DEG = math.degrees(ANGLE_BAND)


@dataclass(frozen=True)
class LoopState:
    """The closed loop at a sample instant, before the controller reads the sample: what a run
    needs to go on from there (``simulate_closed_loop(start=...)``).  body: the absolute body
    states and the wing phase [SI]; internal: the controller's internal states; commands: the
    FMU inputs in force (columns controller.inputs); pending: the commands still in flight,
    (time until due [s], FMU inputs), in order."""
    body: dict
    internal: np.ndarray
    commands: np.ndarray
    pending: tuple = ()


@dataclass
class Run:
    scenario: str
    time: np.ndarray                     # [s], at the samples
    states: dict[str, np.ndarray]        # sampled deviations from the orbit
    commands: dict[str, np.ndarray]      # FMU inputs applied, one value per controller period
    trim: dict[str, float] = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    recovery: Recovery | None = None     # design.recovery.assess of the run
    disturbed: bool = False              # run under a disturbance (judged by lost(), not by the bands)
    final: LoopState | None = None       # the loop at the last sample, before its command

    @property
    def lost(self) -> str:
        """"" when the scenario is held, else why not, in words.  A perturbed run is lost when it
        does not recover (``design.recovery``: attitude within 2 deg and velocities within
        0.02 m/s to the end, no tumble); a run under a persisting disturbance (the disturbance
        inputs, or the FMU's unsteady terms on) may sit off the bands by a steady deviation and
        is lost when it tumbles or stops being finite (its ``recovery`` still says whether it
        got back within the bands)."""
        r = self.recovery
        if r is None or r.recovered:
            return ""
        if self.disturbed:
            return r.reason if (r.tumbled or r.reason.startswith("non-finite")) else ""
        return r.reason


def orbit_reference(fmu, trim_inputs, wing_length) -> dict[str, float]:
    """The body state at phase 0 on the periodic orbit at trim_inputs (``pyfmu.floquet``; position
    and heading 0).  For a design on the sampled hover this is its own trim; for one on the
    averaged model it is the orbit at the averaged trim, which drifts."""
    from pyfmu.floquet import floquet
    fl = floquet(fmu, trim_inputs, wing_length)
    ref = {n: 0.0 for n in BODY_STATES}
    ref.update(fl.orbit_start)
    return ref


def controller_reference(controller) -> dict[str, float]:
    """The reference a controller file carries (its "reference": the body state at the sampling
    instant on the design's orbit), all twelve body states; nothing is recomputed."""
    missing = [s for s in BODY_STATES if s not in controller.trim_states]
    if missing:
        raise ValueError(f"controller {controller.design}: the reference has no value for {', '.join(missing)}")
    return {s: float(controller.trim_states[s]) for s in BODY_STATES}


def with_orbit_reference(controller, fmu, wing_length):
    """The controller with its reference set to the orbit at its trim at phase 0
    (``orbit_reference``): what a design on the averaged model, whose own trim is the averaged
    equilibrium (all zero), is flown against.  Changes the controller in place and returns it."""
    if controller.sampling_phase != 0.0:
        raise ValueError("with_orbit_reference: the orbit is taken at phase 0, the controller samples at "
                         f"{controller.sampling_phase}")
    controller.trim_states = orbit_reference(fmu, controller.trim_inputs, wing_length)
    return controller


# Disturbance scenarios: a force or torque on the body from t = 0, as a fraction of the weight
# (forces) or of weight x wing length (torques): ("step", fraction) or ("sine", fraction, Hz).
DISTURBANCE_SCENARIOS = {
    "roll_torque_step": {"dist_torque_x": ("step", 0.1)},
    "pitch_torque_step": {"dist_torque_y": ("step", 0.1)},
    "yaw_torque_sine": {"dist_torque_z": ("sine", 0.1, 10.0)},
    "side_force_step": {"dist_force_y": ("step", 0.1)},
}


def disturbance_amplitudes(fmu: str | Path, spec: dict) -> dict:
    """{FMU disturbance input: (kind, amplitude [N, N m], *rest)} of a scenario's fractions, by
    the FMU's mass, gravity and wing length (its parameter start values)."""
    md = model_description(fmu)
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"}
    weight = start["mass"] * start["gravity"]
    return {name: (kind, fraction * weight * (start["wing_length"] if "torque" in name else 1.0), *rest)
            for name, (kind, fraction, *rest) in spec.items()}


def disturbance_signals(fmu: str | Path, spec: dict):
    """{FMU disturbance input: d(t)} in SI from a scenario's fractions and the FMU's mass,
    gravity and wing length (its parameter start values)."""
    out = {}
    for name, (kind, amplitude, *rest) in disturbance_amplitudes(fmu, spec).items():
        if kind == "step":
            out[name] = lambda t, a=amplitude: a
        else:
            out[name] = lambda t, a=amplitude, f=rest[0]: a * math.sin(2 * math.pi * f * t)
    return out


# Disturbances at the bound the robust designs take (design.hinf, design.peak): each entry
# ("step", k) or ("sine", k, Hz) is k times the bound of that channel.
BOUND_SCENARIOS = {
    "bound_all_steps": {d: ("step", 1.0) for d in ("dist_force_x", "dist_force_y", "dist_force_z",
                                                   "dist_torque_x", "dist_torque_y", "dist_torque_z")},
    "bound_lift_step": {"dist_force_z": ("step", -1.0)},
    "bound_pitch_torque_step": {"dist_torque_y": ("step", 1.0)},
    "bound_sines": {"dist_force_x": ("sine", 1.0, 10.0), "dist_force_z": ("sine", 1.0, 7.0),
                    "dist_torque_y": ("sine", 1.0, 10.0), "dist_torque_x": ("sine", 1.0, 13.0)},
}

# The flapping FMU with its unsteady aerodynamic terms switched on (docs/model.md): the
# controllers, designed on the quasi-steady model, fly the augmented one.
UNSTEADY_TERMS = {"rotational_circulation": True, "added_mass": True, "wake_capture": True}
UNSTEADY_SCENARIOS = {
    "unsteady_hover": {},
    "unsteady_pitch40": {"theta": math.radians(40)},
    "unsteady_roll30": {"phi": math.radians(30)},
}


def bound_signals(spec: dict, bound: dict[str, float]):
    """{FMU disturbance input: d(t)} [N, N m] of a BOUND_SCENARIOS entry and a bound."""
    out = {}
    for name, (kind, k, *rest) in spec.items():
        if name not in bound:
            raise ValueError(f"bound: no value for {name}")
        amplitude = k * float(bound[name])
        if kind == "step":
            out[name] = lambda t, a=amplitude: a
        else:
            out[name] = lambda t, a=amplitude, f=rest[0]: a * math.sin(2 * math.pi * f * t)
    return out


def simulate_closed_loop(controller: StateFeedback | OutputFeedback, fmu: str | Path, reference: dict[str, float],
                         perturbation: dict[str, float], wingbeats: int = 40, name: str = "",
                         disturbance: dict | None = None, sensor_noise: dict[str, float] | None = None,
                         seed: int = 0, parameters: dict | None = None, delay: float | None = None,
                         sample_phase: float = 0.0, start_reference: dict[str, float] | None = None,
                         start: LoopState | None = None) -> Run:
    """The controller samples the body every controller period, the FMU started at the wingbeat
    phase ``controller.sampling_phase`` (its file's), at reference + perturbation.  reference:
    the body state deviations are taken from (``controller_reference``: the file's own).
    perturbation: initial deviations of body states (SI); disturbance: {dist_* input: d(t)},
    set at every communication step; parameters: FMU parameters set before initialization
    (e.g. UNSTEADY_TERMS).  The controller reads the body states it names
    (``controller.states``: all twelve for state feedback, the measured ones for output
    feedback); sensor_noise {state: standard deviation (SI)} adds independent Gaussian noise to
    each sample it reads (random generator seeded with seed; off by default).  The run records
    the true deviations of all twelve body states.  delay [s]: the plant's sensing-to-wing delay
    (default the controller's own); sample_phase: the first sample is taken sample_phase
    controller periods after the start (the wings flap at the trim commands until then);
    start_reference: the orbit state the run starts from at t = 0 (plus the perturbation;
    default reference), so that with a sample_phase the deviations can be taken from the orbit
    at that phase (reference) while the run starts at phase 0.  start: go on from another run's
    ``final`` loop state (its body states plus the perturbation, its wing phase, its commands in
    force and in flight, the controller's internal states), the first sample at t = 0; the FMU
    is instantiated afresh, so its command filters start at the commands in force (on a settled
    loop, where they are).  The run's ``final`` is the loop at its last sample.  For
    design.campaign."""
    disturbance = disturbance or {}
    sensor_noise = sensor_noise or {}
    unknown = [s for s in sensor_noise if s not in controller.states]
    if unknown:
        raise ValueError(f"sensor_noise: {', '.join(unknown)} not read by the controller ({', '.join(controller.states)})")
    noise_std = np.array([float(sensor_noise.get(s, 0.0)) for s in controller.states])
    if not np.all(np.isfinite(noise_std) & (noise_std >= 0)):
        raise ValueError("sensor_noise: standard deviations must be finite and >= 0")
    rng = np.random.default_rng(seed)
    md = model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = controller.trim_inputs["frequency"]
    T = controller.sample_time or 1.0 / f
    h = T / SUBSTEPS
    delay = controller.delay if delay is None else float(delay)
    t0 = float(sample_phase) * T                   # [s] time of the first sample
    if not (math.isfinite(delay) and delay >= 0 and 0.0 <= sample_phase < 1.0):
        raise ValueError(f"delay {delay!r} s must be >= 0 and sample_phase {sample_phase!r} in [0, 1)")
    if start is not None and (sample_phase or start_reference is not None):
        raise ValueError("start: a run going on from a loop state starts at its sample; "
                         "no sample_phase or start_reference with it")
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu), modelIdentifier="InsectHover",
                      instanceName="verify")
    slave.instantiate()
    states = list(dict.fromkeys([*controller.states, *BODY_STATES]))    # recorded: all; read: the controller's
    read = [states.index(s) for s in controller.states]
    x_ref = np.array([reference.get(s, 0.0) for s in states])
    u_trim = np.array([controller.trim_inputs[i] for i in controller.inputs])
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        origin = start.body if start is not None else reference if start_reference is None else start_reference
        initial = {**{s: origin.get(s, 0.0) for s in states}, **{k: origin.get(k, 0.0) + v for k, v in perturbation.items()}}
        slave.setReal([vr[k] for k in controller.trim_inputs], list(controller.trim_inputs.values()))
        if start is not None:
            initial["wing_phase"] = start.body["wing_phase"]
            slave.setReal([vr[i] for i in controller.inputs], [float(c) for c in start.commands])
        elif controller.sampling_phase:
            initial["wing_phase"] = 2 * math.pi * controller.sampling_phase
        initial = operating_point(initial)       # the body states through their *_start parameters
        slave.setReal([vr[k] for k in initial], list(initial.values()))
        for pname, value in (parameters or {}).items():
            try:
                set_value(slave, md, pname, value)
            except ValueError as exc:
                raise ValueError(f"parameters: {exc}") from None
        slave.exitInitializationMode()
        w = np.zeros(controller.n_internal)            # the controller's internal states
        pending = []                                   # (time when due [s], FMU inputs)
        t_samples, xs, us = [], [], []
        current = u_trim.copy()
        if start is not None:
            w = np.array(start.internal, float)
            pending = [(float(due), np.array(values, float)) for due, values in start.pending]
            current = np.array(start.commands, float)
        final = None
        t = 0.0
        if t0 > 0:
            if disturbance:
                slave.setReal([vr[d] for d in disturbance], [float(fn(t)) for fn in disturbance.values()])
            slave.doStep(t, t0)
            t = t0
        clipped_any = False
        for k in range(wingbeats + 1):
            x = np.array(slave.getReal([vr[s] for s in states])) - x_ref
            if k == wingbeats:
                body = dict(zip(states, x + x_ref))
                body["wing_phase"] = math.fmod(slave.getReal([vr["wing_phase"]])[0], 2 * math.pi)
                final = LoopState(body, w.copy(), current.copy(), tuple((due - t, v) for due, v in pending))
            measured = x[read] + noise_std * rng.standard_normal(len(read)) if sensor_noise else x[read]
            v, w_next = controller.command(measured, w)
            asked = u_trim + controller.mixer @ v
            u, was_clipped = clip(dict(zip(controller.inputs, asked)), controller.input_limits)
            w = controller.conditioned(w_next, asked, np.array([u[i] for i in controller.inputs]))
            clipped_any |= was_clipped
            pending.append((t0 + k * T + delay, np.array([u[i] for i in controller.inputs])))
            t_samples.append(t)
            xs.append(x)
            if k == wingbeats:
                break
            for j in range(SUBSTEPS):
                end = t0 + k * T + (j + 1) * h
                # a command falls due inside this step: step to it exactly, then apply it
                while pending and pending[0][0] < end - 1e-12 * T:
                    due, values = pending.pop(0)
                    if due > t + 1e-12 * T:
                        if disturbance:
                            slave.setReal([vr[d] for d in disturbance], [float(fn(t)) for fn in disturbance.values()])
                        slave.doStep(t, due - t)
                        t = due
                    current = values
                    slave.setReal([vr[i] for i in controller.inputs], list(current))
                if disturbance:
                    slave.setReal([vr[d] for d in disturbance], [float(fn(t)) for fn in disturbance.values()])
                slave.doStep(t, end - t)
                t = end
            us.append(current.copy())
        slave.terminate()
    finally:
        slave.freeInstance()
    run = make_run(controller, name, np.array(t_samples), {s: np.array(xs)[:, i] for i, s in enumerate(states)},
                   np.array(us) if us else np.zeros((0, len(controller.inputs))), perturbation, bool(disturbance),
                   parameters, clipped_any)
    run.final = final
    return run


def make_run(controller, name: str, time: np.ndarray, states: dict[str, np.ndarray], commands: np.ndarray,
             perturbation: dict, disturbed: bool, parameters: dict | None, clipped: bool) -> Run:
    """A Run judged as verify judges it (``assess``, ``metrics``, the disturbed tail) from the
    samples: time [s], states {body state: deviation at each sample}, commands (one row per
    controller period: the FMU inputs in force at its end, columns controller.inputs)."""
    u_trim = np.array([controller.trim_inputs[i] for i in controller.inputs])
    run = Run(scenario=name, time=time, states=states,
              commands={i: commands[:, j] for j, i in enumerate(controller.inputs)}, trim=dict(controller.trim_inputs))
    run.recovery = assess(run.time, run.states)
    # under a persisting disturbance: the disturbance inputs, or the FMU's unsteady terms on
    run.disturbed = disturbed or any(bool((parameters or {}).get(k)) for k in UNSTEADY_TERMS)
    run.metrics = metrics(run, perturbation, u_trim, controller.inputs, clipped, controller.input_limits)
    if disturbed:
        # the last 10 periods: the last 10 samples (by count, not by time: a master on a
        # nanosecond clock samples a few ns short of the sample time)
        tail = np.arange(len(run.time)) >= len(run.time) - 10
        run.metrics["disturbed"] = {s: _tail_summary(run.states[s], tail, s) for s in
                                    ("phi", "theta", "psi", "u", "v", "w", "x", "y", "z")}
    run.metrics["lost"] = run.lost
    return run


def _tail_summary(y: np.ndarray, tail: np.ndarray, state: str) -> dict:
    """Peak |deviation| and the mean over the tail samples; angles wrapped to (-180, 180] deg and
    averaged on the circle (a roll sitting near 180 deg averages to near 180, not to 0)."""
    if state in ("phi", "theta", "psi"):
        a = wrap_angle(y)
        mean = math.atan2(np.mean(np.sin(a[tail])), np.mean(np.cos(a[tail])))
        return {"peak": float(np.max(np.abs(a)) * math.degrees(1)), "final_mean": math.degrees(mean), "unit": "deg"}
    return {"peak": float(np.max(np.abs(y))), "final_mean": float(np.mean(y[tail])),
            "unit": "m/s" if state in ("u", "v", "w") else "m"}


def metrics(run: Run, perturbation: dict, u_trim, inputs, clipped: bool, limits: dict) -> dict:
    """The recovery (``design.recovery.assess``: the time to get and stay with all three angles
    within 2 deg and all three velocities within 0.02 m/s of the orbit, tumble, reason), and per
    perturbed state the time that state alone gets and stays within its band, its peak
    deviation and the error over the last five samples; the peak commands."""
    r = run.recovery
    out = {"clipped": bool(clipped),
           "recovery": {"recovered": r.recovered, "settle_time_s": r.settle_time, "tumbled": r.tumbled,
                        "tumble_time_s": r.tumble_time, "peak_tilt_deg": math.degrees(r.peak_tilt),
                        "reason": r.reason}}
    for key in perturbation:
        angle = key in ("phi", "theta", "psi")
        y = wrap_angle(run.states[key]) if angle else run.states[key]
        scale = math.degrees(1) if angle else 1.0
        out[key] = {"settle_time_s": float(r.settle_times.get(key, math.inf)), "peak": float(np.max(np.abs(y)) * scale),
                    "final_error": float(np.max(np.abs(y[-5:])) * scale), "unit": "deg" if angle else "m/s"}
    peaks = {}
    for j, name in enumerate(inputs):
        if run.commands[name].size:
            lo, hi = limits[name]
            peaks[name] = {"min": float(run.commands[name].min()), "max": float(run.commands[name].max()),
                           "limits": [lo, hi]}
    out["commands"] = peaks
    return out
