"""The controller's plain-C law (fmu_src/controller/controller_law.c, compiled alone, no FMI
glue): its commands equal design.controller's (an independent implementation in NumPy) for
both kinds of file, and flying the plant FMU with its schedule (samples every sample_time,
commands released after the delay) reproduces design.verify.simulate_closed_loop."""
import copy
import ctypes
import math

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from design.controller import OutputFeedback
from design.export import law_arrays
from design.lqr import lqr
from design.mixer import clip
from design.recovery import assess
from design.verify import SCENARIOS, SUBSTEPS, controller_reference, simulate_closed_loop
from pyfmu.simulate import BODY_STATES, model_description, operating_point, unzipped
from controller_law_c import Clock, compile_law, fill, vec

DELAY = 5e-3


@pytest.fixture(scope="module")
def dll(tmp_path_factory):
    return compile_law(tmp_path_factory.mktemp("law"))


@pytest.fixture(scope="module")
def sampled_lqr(sampled_plant):
    c = lqr(sampled_plant, sampled_plant.sample_time, delay=DELAY)
    c.species = "drosophila"
    return c


def python_command(ctrl, e, w):
    """design.controller's sample: v, w_next, the clipped command (as design.verify does)."""
    v, w_next = ctrl.command(e, w)
    asked = np.array([ctrl.trim_inputs[i] for i in ctrl.inputs]) + ctrl.mixer @ v
    u, _ = clip(dict(zip(ctrl.inputs, asked)), ctrl.input_limits)
    u = np.array([u[i] for i in ctrl.inputs])
    return u, ctrl.conditioned(w_next, asked, u)


def c_command(dll, law, y, w):
    wc = vec(w)
    u = vec(np.zeros(law.n_inputs))
    dll.controller_law_command(ctypes.byref(law), vec(y), wc, u)
    return np.array(u[:law.n_inputs]), np.array(wc[:law.n_internal])


def check_commands(dll, ctrl, scale, rng, samples=50):
    arrays = law_arrays(ctrl)
    law = fill(arrays)
    msg = ctypes.create_string_buffer(256)
    assert dll.controller_law_check(ctypes.byref(law), msg, 256) == 0, msg.value
    w = np.zeros(ctrl.n_internal)
    clipped = 0
    for _ in range(samples):
        e = scale * rng.standard_normal(len(ctrl.states))
        y = arrays["reference"] + e
        u_py, w_py = python_command(ctrl, e, w)
        u_c, w_c = c_command(dll, law, y, w)
        np.testing.assert_allclose(u_c, u_py, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(w_c, w_py, rtol=1e-12, atol=1e-12)
        lo, hi = arrays["input_low"], arrays["input_high"]
        clipped += np.any((u_py == lo) | (u_py == hi))
        w = w_py
    return clipped


def test_state_feedback_commands_equal_python(dll, sampled_lqr):
    rng = np.random.default_rng(1)
    check_commands(dll, sampled_lqr, 0.01, rng)
    assert check_commands(dll, sampled_lqr, 3.0, rng) > 0     # large deviations: the limits act


def test_state_feedback_with_anti_windup_commands_equal_python(dll, sampled_lqr):
    """The state-feedback file's anti_windup (design.antiwindup: the command model fed the
    applied commands) is applied by the C law as by design.controller, clipped samples included."""
    from design.antiwindup import with_anti_windup
    ctrl = with_anti_windup(copy.deepcopy(sampled_lqr))
    assert np.any(ctrl.anti_windup != 0)
    rng = np.random.default_rng(3)
    check_commands(dll, ctrl, 0.01, rng)
    assert check_commands(dll, ctrl, 3.0, rng) > 0


def test_output_feedback_commands_equal_python(dll, sampled_lqr):
    """A random output-feedback law on four measured states with anti-windup and a mixer."""
    rng = np.random.default_rng(2)
    base = sampled_lqr
    states, nc, m = ("theta", "q", "phi", "p"), 6, len(base.virtual)
    ctrl = OutputFeedback(design="random", states=states, virtual=base.virtual, inputs=base.inputs,
                          mixer=base.mixer, Ac=0.3 * rng.standard_normal((nc, nc)), Bc=rng.standard_normal((nc, 4)),
                          Cc=0.1 * rng.standard_normal((m, nc)), Dc=0.1 * rng.standard_normal((m, 4)),
                          sample_time=base.sample_time, delay=DELAY, trim_inputs=base.trim_inputs,
                          trim_states=base.trim_states, input_limits=base.input_limits,
                          anti_windup=0.5 * rng.standard_normal((nc, len(base.inputs))))
    check_commands(dll, ctrl, 0.01, rng)
    assert check_commands(dll, ctrl, 20.0, rng) > 0


def test_bad_law_refused_with_its_name(dll, sampled_lqr):
    arrays = law_arrays(sampled_lqr)
    msg = ctypes.create_string_buffer(256)
    for key, value, word in (("sample_time", math.nan, b"sample_time"), ("delay", -1.0, b"delay"),
                             ("n_internal", 41, b"n_internal"), ("n_states", 13, b"n_states")):
        bad = fill(arrays)
        setattr(bad, key, value)
        assert dll.controller_law_check(ctypes.byref(bad), msg, 256) == 1
        assert word in msg.value
    bad = fill(arrays)
    bad.D[2][7] = math.nan
    assert dll.controller_law_check(ctypes.byref(bad), msg, 256) == 1 and b"D" in msg.value
    bad = fill(arrays)
    bad.reference[3] = math.inf
    assert dll.controller_law_check(ctypes.byref(bad), msg, 256) == 1 and b"reference[3]" in msg.value


def fly_with_c_clock(dll, ctrl, fmu, perturbation, wingbeats, substeps=SUBSTEPS):
    """The plant FMU in a plain FMPy loop at step T/substeps; at every communication point the C
    clock is advanced with the plant's outputs and its output applied to the plant's inputs."""
    arrays = law_arrays(ctrl)
    law = fill(arrays)
    clock = Clock()
    md = model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu), modelIdentifier="InsectHover", instanceName="c")
    slave.instantiate()
    ref = controller_reference(ctrl)
    T = arrays["sample_time"]
    h = T / substeps
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr[k] for k in ctrl.trim_inputs], list(ctrl.trim_inputs.values()))
        start = {**ref, **{k: ref[k] + v for k, v in perturbation.items()}}
        if ctrl.sampling_phase:
            start["wing_phase"] = 2 * math.pi * ctrl.sampling_phase
        start = operating_point(start)
        slave.setReal([vr[k] for k in start], list(start.values()))
        slave.exitInitializationMode()
        dll.controller_clock_reset(ctypes.byref(law), ctypes.byref(clock), 0.0)
        read = [vr[s] for s in ctrl.states]
        xs = []
        for n in range(wingbeats * substeps + 1):
            t = n * h
            y = slave.getReal(read)
            if n % substeps == 0:
                xs.append(np.array(slave.getReal([vr[s] for s in BODY_STATES])) - np.array([ref[s] for s in BODY_STATES]))
            if n == wingbeats * substeps:
                break
            dll.controller_clock_advance(ctypes.byref(law), ctypes.byref(clock), t, vec(y))
            slave.setReal([vr[i] for i in ctrl.inputs], list(clock.output[:law.n_inputs]))
            slave.doStep(t, h)
        slave.terminate()
    finally:
        slave.freeInstance()
    xs = np.array(xs)
    time = T * np.arange(len(xs))
    return time, {s: xs[:, i] for i, s in enumerate(BODY_STATES)}


@pytest.mark.parametrize("aligned", [True, False], ids=["delay-on-step", "delay-5ms"])
def test_c_clock_flies_like_verify(dll, sampled_lqr, fmu, aligned):
    """Pitch 40 deg. With the delay a whole number of communication steps (17 T/16) the loop is
    verify's, step for step: states within 1e-6 at every sample.  With the file's 5 ms delay the
    command waits for the next communication point (up to T/16 late): same settle time to one
    sample."""
    ctrl = copy.deepcopy(sampled_lqr)
    T = ctrl.sample_time
    if aligned:
        ctrl.delay = 17 * T / SUBSTEPS
    wingbeats = 60
    run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SCENARIOS["pitch40"], wingbeats=wingbeats)
    time, states = fly_with_c_clock(dll, ctrl, fmu, SCENARIOS["pitch40"], wingbeats)
    assert len(time) == len(run.time)
    rec = assess(time, states)
    assert run.recovery.recovered and rec.recovered
    assert abs(rec.settle_time - run.recovery.settle_time) <= T * (1 + 1e-9)
    if aligned:
        for s in BODY_STATES:
            np.testing.assert_allclose(states[s], run.states[s], rtol=0, atol=1e-6, err_msg=s)
    print(f"settle {run.recovery.settle_time:.5f} s (verify) vs {rec.settle_time:.5f} s (C law), aligned={aligned}")
