"""Controller.fmu (design.export.export_controller, `hoverfmu export`): the controller file's
law behind the plant's generic FMI glue.  It passes FMPy's validation and `fmutool -check`;
flown against the plant FMU in a plain FMPy loop (both stepped with the same communication
step, outputs copied to inputs by name) it gives design.verify's recovery; bad parameters are
refused with fmi2Error and their name."""
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import fmi_driver as drv
from design.export import export_controller
from design.recovery import assess
from design.verify import SCENARIOS, SUBSTEPS, controller_reference, simulate_closed_loop
from pyfmu.simulate import BODY_STATES, model_description, operating_point, unzipped

DELAY = 5e-3
WINGBEATS = 60


@pytest.fixture(scope="module")
def hinfsyn_file(sampled_plant, tmp_path_factory):
    from design.hinfsyn import hinfsyn
    from pyfmu import analysis
    c = hinfsyn(sampled_plant, sampled_plant.sample_time, delay=DELAY,
                disturbance_bound=analysis.disturbance_bound("drosophila"))
    c.species = "drosophila"
    return c.save(tmp_path_factory.mktemp("hinfsyn") / "hinfsyn.json")


@pytest.fixture(scope="module")
def controller_fmu(lqr_file, tmp_path_factory):
    return export_controller(lqr_file, tmp_path_factory.mktemp("ctl"))


def test_validators_accept_it(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []
    md = model_description(controller_fmu)
    names = {v.name: v.causality for v in md.modelVariables}
    assert all(names[s] == "input" for s in BODY_STATES)
    assert names["frequency"] == names["stroke_amplitude_left"] == "output"
    assert md.modelExchange is None and md.coSimulation.modelIdentifier == "Controller"


def test_model_exchange_refused(controller_fmu):
    """Co-Simulation only (its modelDescription has no ModelExchange): fmi2Instantiate as ME is NULL."""
    from ctypes import byref
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2ModelExchange
    md = model_description(controller_fmu)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(controller_fmu), modelIdentifier="Controller",
                    instanceName="me")
    cb = fmi2CallbackFunctions()
    try:
        c = fmu.fmi2Instantiate(b"me", fmi2ModelExchange, md.guid.encode(), b"", byref(cb), 0, 0)
        assert not c
    finally:
        fmu.freeLibrary()


def test_law_beyond_the_c_maximum_refused(lqr_file):
    from design.controller import ControllerError, load_controller
    from design.export import law_arrays
    ctrl = load_controller(lqr_file)
    n = 41
    ctrl.F_internal, ctrl.G_internal = np.zeros((n, n)), np.zeros((n, len(ctrl.virtual)))
    ctrl.H_internal = np.zeros((n, len(ctrl.states)))
    ctrl.K = np.hstack([ctrl.K[:, :len(ctrl.states)], np.zeros((len(ctrl.virtual), n))])
    with pytest.raises(ControllerError, match="41 internal"):
        law_arrays(ctrl)
    ctrl = load_controller(lqr_file)
    ctrl.delay = 15 * ctrl.sample_time
    with pytest.raises(ControllerError, match="delay"):
        law_arrays(ctrl)


@pytest.mark.skipif(shutil.which("fmutool") is None, reason="fmutool (pip fmu-manipulation-toolbox) not installed")
def test_fmutool_check(controller_fmu):
    done = subprocess.run(["fmutool", "-input", str(controller_fmu), "-check"], capture_output=True, text=True)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert "No semantic error" in out and "compliant with FMI-2.0" in out, out


def test_cli_export_prints_path(lqr_file, tmp_path):
    done = subprocess.run([sys.executable, "-m", "pyfmu.cli", "export", str(lqr_file), "--out", str(tmp_path),
                           "--set", "delay=0.004"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    path = done.stdout.strip().splitlines()[-1]
    assert path == str(tmp_path / "Controller.fmu")
    delay = next(v for v in model_description(path).modelVariables if v.name == "delay")
    assert float(delay.start) == 0.004
    bad = subprocess.run([sys.executable, "-m", "pyfmu.cli", "export", str(lqr_file), "--out", str(tmp_path),
                          "--set", "A[99,1]=1"], capture_output=True, text=True)
    assert bad.returncode != 0 and "A[99,1]" in bad.stderr


def fly_two_fmus(plant_fmu, ctl_fmu, ctrl, perturbation, wingbeats, substeps=SUBSTEPS):
    """Plant and controller FMUs in a plain FMPy loop at step T/substeps: at each communication
    point the plant's outputs go to the controller's inputs of the same names, the controller's
    outputs to the plant's inputs, then both step.  The body state deviations at the samples."""
    pmd, cmd = model_description(plant_fmu), model_description(ctl_fmu)
    pvr = {v.name: v.valueReference for v in pmd.modelVariables}
    cvr = {v.name: v.valueReference for v in cmd.modelVariables}
    c_in = [v.name for v in cmd.modelVariables if v.causality == "input"]
    c_out = [v.name for v in cmd.modelVariables if v.causality == "output"]
    plant = FMU2Slave(guid=pmd.guid, unzipDirectory=unzipped(plant_fmu), modelIdentifier="InsectHover",
                      instanceName="plant")
    ctl = FMU2Slave(guid=cmd.guid, unzipDirectory=unzipped(ctl_fmu), modelIdentifier="Controller",
                    instanceName="controller")
    ref = controller_reference(ctrl)
    T = ctrl.sample_time
    h = T / substeps
    xs = []
    plant.instantiate()
    ctl.instantiate()
    try:
        for fmu in (plant, ctl):
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        plant.setReal([pvr[k] for k in ctrl.trim_inputs], list(ctrl.trim_inputs.values()))
        start = {**ref, **{k: ref[k] + v for k, v in perturbation.items()}}
        if ctrl.sampling_phase:
            start["wing_phase"] = 2 * math.pi * ctrl.sampling_phase
        start = operating_point(start)
        plant.setReal([pvr[k] for k in start], list(start.values()))
        for fmu in (plant, ctl):
            fmu.exitInitializationMode()
        for n in range(wingbeats * substeps + 1):
            t = n * h
            if n % substeps == 0:
                xs.append(np.array(plant.getReal([pvr[s] for s in BODY_STATES])) - np.array([ref[s] for s in BODY_STATES]))
            if n == wingbeats * substeps:
                break
            ctl.setReal([cvr[s] for s in c_in], plant.getReal([pvr[s] for s in c_in]))
            plant.setReal([pvr[u] for u in c_out], ctl.getReal([cvr[u] for u in c_out]))
            plant.doStep(t, h)
            ctl.doStep(t, h)
        for fmu in (plant, ctl):
            fmu.terminate()
    finally:
        plant.freeInstance()
        ctl.freeInstance()
    xs = np.array(xs)
    return T * np.arange(len(xs)), {s: xs[:, i] for i, s in enumerate(BODY_STATES)}


def check_against_verify(path, fmu, tmp_path, aligned):
    from design.controller import load_controller
    ctrl = load_controller(path)
    settings = {}
    if aligned:                       # the delay a whole number of communication steps (0: feedthrough)
        ctrl.delay = {"step": 17 * ctrl.sample_time / SUBSTEPS, "zero": 0.0}[aligned]
        settings = {"delay": ctrl.delay}
    ctl_fmu = export_controller(path, tmp_path, settings)
    # delay 0: the command reaches the plant at its own sample (direct feedthrough); the design,
    # made for 5 ms, does not hold pitch 40 so, hence a few samples only, compared state by state
    wingbeats = 4 if aligned == "zero" else WINGBEATS
    run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SCENARIOS["pitch40"], wingbeats=wingbeats)
    time, states = fly_two_fmus(fmu, ctl_fmu, ctrl, SCENARIOS["pitch40"], wingbeats)
    rec = assess(time, states)
    if aligned != "zero":
        assert run.recovery.recovered and rec.recovered, (run.recovery.reason, rec.reason)
        assert abs(rec.settle_time - run.recovery.settle_time) <= ctrl.sample_time * (1 + 1e-9)
    diff = {s: float(np.max(np.abs(states[s] - run.states[s]))) for s in BODY_STATES}
    worst = max(diff.values())
    print(f"{ctrl.design}: settle {run.recovery.settle_time:.5f} s (verify), {rec.settle_time:.5f} s "
          f"(two FMUs), max state difference {worst:.2e} ({max(diff, key=diff.get)}), delay={aligned}")
    if aligned:
        for s in BODY_STATES:
            np.testing.assert_allclose(states[s], run.states[s], rtol=0, atol=1e-6, err_msg=s)


@pytest.mark.parametrize("aligned", ["step", "zero", None], ids=["delay-on-step", "delay-zero", "delay-5ms"])
def test_lqr_two_fmus_fly_like_verify(lqr_file, fmu, tmp_path, aligned):
    check_against_verify(lqr_file, fmu, tmp_path, aligned)


@pytest.mark.parametrize("aligned", ["step", None], ids=["delay-on-step", "delay-5ms"])
def test_hinfsyn_two_fmus_fly_like_verify(hinfsyn_file, fmu, tmp_path, aligned):
    check_against_verify(hinfsyn_file, fmu, tmp_path, aligned)


@pytest.mark.parametrize("name, value, word", [("delay", math.nan, "delay"), ("A[1,1]", math.nan, "A[1,1]"),
                                               ("sample_time", math.inf, "sample_time"),
                                               ("reference[8]", math.nan, "reference[8]")])
def test_bad_parameter_refused_with_its_name(controller_fmu, name, value, word):
    inst = drv.instantiate(controller_fmu, "CS", name="ctl")
    try:
        assert drv.status_of(inst.fmu.fmi2SetupExperiment, inst.c, 0, 0.0, 0.0, 0, 0.0) == drv.OK
        assert drv.status_of(inst.fmu.fmi2EnterInitializationMode, inst.c) == drv.OK
        assert drv.set_real(inst, name, value) == drv.ERROR
        assert any(word in m for m in drv.error_messages(inst)), inst.log
    finally:
        drv.free(inst)


@pytest.mark.parametrize("name, value, word", [("delay", -0.001, "delay"), ("sample_time", 0.0, "sample_time"),
                                               ("sampling_phase", 1.0, "sampling_phase"),
                                               ("input_low[1]", 3.0, "input limits")])
def test_inadmissible_parameter_refused_at_initialization(controller_fmu, name, value, word):
    inst = drv.instantiate(controller_fmu, "CS", name="ctl")
    try:
        drv.status_of(inst.fmu.fmi2SetupExperiment, inst.c, 0, 0.0, 0.0, 0, 0.0)
        drv.status_of(inst.fmu.fmi2EnterInitializationMode, inst.c)
        assert drv.set_real(inst, name, value) == drv.OK
        assert drv.status_of(inst.fmu.fmi2ExitInitializationMode, inst.c) == drv.ERROR
        assert any(word in m for m in drv.error_messages(inst)), inst.log
    finally:
        drv.free(inst)


EXERCISE = r'''
import math, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
ins = [v.name for v in md.modelVariables if v.causality == "input"]
outs = [v.name for v in md.modelVariables if v.causality == "output"]
T = float(next(v.start for v in md.modelVariables if v.name == "sample_time"))
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="Controller", instanceName="c")
fmu.instantiate()
rng = np.random.default_rng(0)

def run(n, t0):
    got = []
    for k in range(n):
        fmu.setReal([vr[s] for s in ins], list(0.05 * rng.standard_normal(len(ins))))
        got.append(fmu.getReal([vr[u] for u in outs]))
        fmu.doStep(t0 + k * T / 8, T / 8)
    return np.array(got)

for life in range(2):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    run(40, 0.0)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)
    rng = np.random.default_rng(1); a = run(30, 40 * T / 8)
    fmu.setFMUState(fmu.deserializeFMUState(blob))
    rng = np.random.default_rng(1); b = run(30, 40 * T / 8)
    assert np.array_equal(a, b), "restored state differs"
    assert np.all(np.isfinite(a))
    fmu.freeFMUState(state)
    fmu.reset()
try:
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["delay"]], [math.nan])
    raise SystemExit("NaN accepted")
except Exception as exc:
    if isinstance(exc, SystemExit):
        raise
fmu.freeInstance()
print("ok")
'''


def test_under_address_and_undefined_behaviour_sanitizers(lqr_file, tmp_path):
    """Controller.fmu built with ASan+UBSan: runs, FMU states (get, serialize, restore: the
    same outputs again), reset, a refused NaN, with no sanitizer report."""
    import os

    from test_fmi_robustness import _asan_runtime
    runtime = _asan_runtime()
    if runtime is None:
        pytest.skip("gcc's AddressSanitizer runtime (gcc -print-file-name=libasan.so) is not available")
    fmu_path = export_controller(lqr_file, tmp_path, sanitize=True)
    script = tmp_path / "exercise.py"
    script.write_text(EXERCISE)
    env = dict(os.environ, LD_PRELOAD=runtime, PYTHONMALLOC="malloc", ASAN_OPTIONS="detect_leaks=0:abort_on_error=1",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    proc = subprocess.run([sys.executable, str(script), str(fmu_path)], capture_output=True, text=True, env=env,
                          timeout=600)
    assert "AddressSanitizer" not in proc.stderr and "runtime error" not in proc.stderr, proc.stderr[-4000:]
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stdout[-2000:] + proc.stderr[-4000:]
