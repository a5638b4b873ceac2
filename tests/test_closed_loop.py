"""The closed loop as a standard system (design.closedloop, `hoverfmu export`, `hoverfmu verify
--master`): ClosedLoop.ssp and ClosedLoop.fmu fly as design.verify does.

Oracle: the project's own loop (design.verify.simulate_closed_loop, which steps the plant FMU
and applies the law in Python) against three independent masters flying the plant FMU with
Controller.fmu: fmpy.ssp, the fmucontainer FMU in FMPy, libcosim.  Where the communication
points are the same (the delay a whole number of steps; for libcosim, whose clock counts
nanoseconds, verify run on libcosim's clock) the body states agree to 1e-6 at every sample;
with the file's 5 ms delay (not on a step: each master releases the command at the first
communication point after it, verify at it) the settle times agree to one sample."""
import math
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from design.closedloop import (MASTERS, ClosedLoopError, export_closed_loop, fly, libcosim_controller_values,
                               read_parameter_set)
from design.controller import load_controller
from design.verify import (DISTURBANCE_SCENARIOS, SCENARIOS, SUBSTEPS, UNSTEADY_TERMS, controller_reference,
                           disturbance_signals, simulate_closed_loop)
from pyfmu.simulate import BODY_STATES, model_description

SHORT = 12          # wingbeats where the states are compared sample by sample
LONG = 40           # wingbeats where the settle times are compared (pitch 40 settles in ~10, roll 30 in ~21)

needs_container = pytest.mark.skipif(shutil.which("fmucontainer") is None,
                                     reason="fmucontainer (pip install fmu-manipulation-toolbox) not installed")


def has_libcosim():
    try:
        import libcosimpy  # noqa: F401
        return True
    except ImportError:
        return False


def available(master):
    if master == "container" and shutil.which("fmucontainer") is None:
        pytest.skip("fmucontainer (pip install fmu-manipulation-toolbox) not installed")
    if master == "libcosim" and not has_libcosim():
        pytest.skip("libcosimpy not installed (pip install libcosimpy)")


@pytest.fixture(scope="module")
def aligned_delay(lqr_file):
    """17 communication steps: a delay near 5 ms on the masters' grid (T/16)."""
    return 17 * load_controller(lqr_file).sample_time / SUBSTEPS


@pytest.fixture(scope="module")
def aligned(lqr_file, fmu, aligned_delay, tmp_path_factory):
    return export_closed_loop(lqr_file, tmp_path_factory.mktemp("aligned"), {"delay": aligned_delay}, plant_fmu=fmu,
                              container=shutil.which("fmucontainer") is not None)


@pytest.fixture(scope="module")
def as_designed(lqr_file, fmu, tmp_path_factory):
    return export_closed_loop(lqr_file, tmp_path_factory.mktemp("designed"), plant_fmu=fmu,
                              container=shutil.which("fmucontainer") is not None)


SCENARIO_CASES = {
    "pitch40": (SCENARIOS["pitch40"], None),
    "roll30": (SCENARIOS["roll30"], None),
    "pitch_torque_step": ({}, "pitch_torque_step"),
    "yaw_torque_sine": ({}, "yaw_torque_sine"),
}


def verify_run(ctrl, fmu, case, wingbeats, parameters=None):
    perturbation, dist = SCENARIO_CASES[case]
    signals = disturbance_signals(fmu, DISTURBANCE_SCENARIOS[dist]) if dist else None
    return simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), perturbation, wingbeats=wingbeats, name=case,
                                disturbance=signals, parameters=parameters)


def master_run(master, ctrl, files, fmu, case, wingbeats, parameters=None):
    perturbation, dist = SCENARIO_CASES[case]
    signals = disturbance_signals(fmu, DISTURBANCE_SCENARIOS[dist]) if dist else None
    return fly(master, ctrl, files, controller_reference(ctrl), perturbation, wingbeats, case, signals, parameters)


def assert_same_states(run, ref_run, what):
    assert len(run.time) == len(ref_run.time)
    np.testing.assert_allclose(run.time, ref_run.time, rtol=0, atol=1e-12)
    for s in BODY_STATES:
        np.testing.assert_allclose(run.states[s], ref_run.states[s], rtol=0, atol=1e-6, err_msg=f"{what}: {s}")


# ---------------------------------------------------------------------------------------------
# The files

def test_ssp_connects_by_name_and_carries_the_parameter_set(lqr_file, fmu, tmp_path):
    """SystemStructure.ssd passes FMPy's SSD schema; every Controller.fmu input comes from the
    plant output of its name and every output goes to the plant input of its name; the parameter
    set has every plant parameter, the start on the file's reference at its phase, and the --set
    values (absolute, SI)."""
    from fmpy.ssp.ssd import read_ssd
    files = export_closed_loop(lqr_file, tmp_path, {"theta_start": 0.698, "dist_torque_y": 1e-10, "delay": 0.004},
                               plant_fmu=fmu, container=False)
    ssd = read_ssd(str(files.ssp), validate=True)
    comps = {c.name: c for c in ssd.system.elements}
    assert set(comps) == {"plant", "controller"}
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    ctl = model_description(files.controller_fmu)
    want = {("plant", v.name, "controller", v.name) if v.causality == "input" else ("controller", v.name, "plant", v.name)
            for v in ctl.modelVariables if v.causality in ("input", "output")}
    assert pairs == want and len(want) == 12 + 9
    with zipfile.ZipFile(files.ssp) as z:
        assert {"SystemStructure.ssd", "resources/ClosedLoop.ssv", "resources/InsectHover.fmu",
                "resources/Controller.fmu"} <= set(z.namelist())
    values = read_parameter_set(files.ssp)
    plant_params = {v.name for v in model_description(fmu).modelVariables if v.causality == "parameter"}
    assert plant_params <= set(values)
    ctrl = load_controller(lqr_file)
    ref = controller_reference(ctrl)
    assert values["theta_start"] == 0.698 and values["dist_torque_y"] == 1e-10
    assert values["q_start"] == ref["q"] and values["u_start"] == ref["u"]
    assert values["wing_phase_start"] == 2 * math.pi * ctrl.sampling_phase
    assert values["tethered"] is False and values["added_mass"] is False       # Booleans as bool, not "false"
    assert values["n_blade_elements"] == 8
    delay = next(v for v in ctl.modelVariables if v.name == "delay")
    assert float(delay.start) == 0.004


@pytest.mark.parametrize("setting, word", [("nonsense=1", "nonsense"), ("frequency=200", "frequency"),
                                           ("mass=-1", "mass"), ("tethered=maybe", "tethered"),
                                           ("theta_start=nan", "theta_start")])
def test_bad_settings_refused_with_their_name(lqr_file, fmu, tmp_path, setting, word):
    """An unknown name, a plant input the controller drives, a value the plant refuses (named by
    the plant's own check, before any master that aborts on fmi2Error sees it), a malformed
    Boolean, NaN."""
    name, value = setting.split("=")
    with pytest.raises(ClosedLoopError, match=word):
        export_closed_loop(lqr_file, tmp_path, {name: value}, plant_fmu=fmu, container=False)


@needs_container
def test_container_validates_and_exposes_the_plant(aligned, fmu):
    """ClosedLoop.fmu passes FMPy's validation and fmutool -check; the body states and the
    commands are its outputs, the plant's parameters and disturbance inputs exposed with the
    parameter set's values."""
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(aligned.container)) == []
    if shutil.which("fmutool"):
        done = subprocess.run(["fmutool", "-input", str(aligned.container), "-check"], capture_output=True, text=True)
        out = done.stdout + done.stderr
        assert done.returncode == 0 and "No semantic error" in out and "compliant with FMI-2.0" in out, out
    md = model_description(aligned.container)
    causality = {v.name: v.causality for v in md.modelVariables}
    assert all(causality[s] == "output" for s in BODY_STATES)
    assert causality["command.stroke_amplitude_left"] == "output"
    assert causality["dist_torque_y"] == "input" and causality["insecthover.theta_start"] == "parameter"
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["insecthover.q_start"]) == aligned.parameters["q_start"]


@needs_container
def test_container_steps_internally(aligned):
    """ClosedLoop.fmu flown at a communication step of one sample time gives, at the samples,
    the same body states as at its internal step (sample_time/16), bit for bit: it exchanges
    between its FMUs at its own step."""
    from design.closedloop import run_container
    start = {"theta_start": aligned.parameters["theta_start"] + math.radians(40)}
    _, fine, _ = run_container(aligned.container, start, 6 * SUBSTEPS, aligned.step)
    _, coarse, _ = run_container(aligned.container, start, 6 * SUBSTEPS, aligned.step, every=SUBSTEPS)
    for s in BODY_STATES:
        assert np.array_equal(fine[s][::SUBSTEPS], coarse[s]), s


def test_controller_fmu_returns_its_infinite_limits(aligned):
    """A master that reads every variable (libcosim does) gets Controller.fmu's "no limit"
    parameters as infinities, not fmi2Error (libcosim aborts the process on that)."""
    from fmpy.fmi2 import FMU2Slave

    from pyfmu.simulate import unzipped
    md = model_description(aligned.controller_fmu)
    infinite = [v for v in md.modelVariables if v.start in ("INF", "-INF")]
    assert infinite, "the LQR file has unlimited virtual controls"
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(aligned.controller_fmu), modelIdentifier="Controller",
                    instanceName="limits")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        got = fmu.getReal([v.valueReference for v in infinite])
        assert got == [math.inf if v.start == "INF" else -math.inf for v in infinite]
    finally:
        fmu.terminate()
        fmu.freeInstance()


# ---------------------------------------------------------------------------------------------
# Agreement with verify

@pytest.mark.parametrize("master", ["ssp", "container"])
@pytest.mark.parametrize("case", list(SCENARIO_CASES))
def test_same_steps_same_states(master, case, lqr_file, fmu, aligned, aligned_delay):
    """The delay on the grid: fmpy.ssp and the container give verify's body states to 1e-6 at
    every sample (pitch 40, roll 30, a torque step, a torque sine).  fmpy.ssp cannot apply a
    time-varying disturbance (no connector for it): refused, naming it."""
    available(master)
    ctrl = load_controller(lqr_file)
    ctrl.delay = aligned_delay
    if master == "ssp" and case == "yaw_torque_sine":
        with pytest.raises(ClosedLoopError, match="dist_torque_z"):
            master_run(master, ctrl, aligned, fmu, case, SHORT)
        return
    assert_same_states(master_run(master, ctrl, aligned, fmu, case, SHORT), verify_run(ctrl, fmu, case, SHORT),
                       f"{master} {case}")


@pytest.mark.parametrize("master", ["ssp", "container", "libcosim"])
def test_boolean_parameters_applied(master, lqr_file, fmu, aligned, aligned_delay):
    """The unsteady terms switched on (Booleans true) and tethered left false: verify's states
    (FMPy's SSP alone would read the .ssv's "false" as true and hold the body still)."""
    available(master)
    ctrl = load_controller(lqr_file)
    ctrl.delay = aligned_delay
    run = master_run(master, ctrl, aligned, fmu, "pitch40", 4, UNSTEADY_TERMS)
    if master == "libcosim":
        clock = libcosim_controller_values(aligned.controller_fmu, aligned.step)
        ctrl.sample_time, ctrl.delay = clock["sample_time"], clock["delay"]
    assert_same_states(run, verify_run(ctrl, fmu, "pitch40", 4, UNSTEADY_TERMS), f"{master} unsteady")


def test_sampling_phase_through_the_parameter_set(lqr_file, fmu, aligned_delay, tmp_path):
    """A file that samples at a quarter wingbeat: the parameter set starts the plant there
    (wing_phase_start = pi/2) and fmpy.ssp gives verify's states (same file, same start)."""
    ctrl = load_controller(lqr_file)
    ctrl.sampling_phase = 0.25
    path = ctrl.save(tmp_path / "phase.json")
    files = export_closed_loop(path, tmp_path, {"delay": aligned_delay}, plant_fmu=fmu, container=False)
    assert files.parameters["wing_phase_start"] == math.pi / 2
    ctrl = load_controller(path)
    ctrl.delay = aligned_delay
    assert_same_states(master_run("ssp", ctrl, files, fmu, "pitch40", 4), verify_run(ctrl, fmu, "pitch40", 4),
                       "ssp phase 0.25")


@pytest.mark.parametrize("case", list(SCENARIO_CASES))
def test_libcosim_on_its_clock(case, lqr_file, fmu, aligned):
    """libcosim counts whole nanoseconds: with its step (T/16 rounded) and Controller.fmu's
    sample time and delay on it, it gives the body states of verify run at that sample time
    and delay, to 1e-6 at every sample."""
    available("libcosim")
    ctrl = load_controller(lqr_file)
    clock = libcosim_controller_values(aligned.controller_fmu, aligned.step)
    run = master_run("libcosim", ctrl, aligned, fmu, case, SHORT)
    ctrl.sample_time, ctrl.delay = clock["sample_time"], clock["delay"]
    assert_same_states(run, verify_run(ctrl, fmu, case, SHORT), f"libcosim {case}")



@pytest.mark.parametrize("shrink", [0.0, 1e-6, -1e-6])
def test_report_tail_is_the_last_ten_samples(lqr_file, shrink):
    """The disturbed report's "mean of the last 10 periods" is over the last 10 samples, also when
    a master's samples fall a little short of (libcosim's nanosecond clock) or past the file's
    sample time."""
    from design.verify import make_run
    ctrl = load_controller(lqr_file)
    n = 31
    time = np.arange(n) * ctrl.sample_time * (1 - shrink)
    states = {s: np.zeros(n) for s in BODY_STATES}
    states["u"] = np.arange(n) * 1e-3                      # m/s: the last 10 average to 25.5e-3
    run = make_run(ctrl, "tail", time, states, np.zeros((n - 1, len(ctrl.inputs))), {}, True, None, False)
    assert run.metrics["disturbed"]["u"]["final_mean"] == pytest.approx(np.mean(np.arange(21, 31)) * 1e-3, rel=1e-12)


def settle_sample(run) -> int:
    k = run.recovery.settle_time / (run.time[1] - run.time[0])
    assert abs(k - round(k)) < 1e-6
    return round(k)


@pytest.mark.parametrize("case", ["pitch40", "roll30"])
def test_settle_times_agree_to_one_sample(case, lqr_file, fmu, as_designed):
    """The file's 5 ms delay (17.4 communication steps): every master recovers, with verify's
    settle time to one sample."""
    ctrl = load_controller(lqr_file)
    ref = verify_run(ctrl, fmu, case, LONG)
    assert ref.recovery.recovered, ref.recovery.reason
    for master in MASTERS[1:]:
        if (master == "container" and as_designed.container is None) or (master == "libcosim" and not has_libcosim()):
            continue
        run = master_run(master, ctrl, as_designed, fmu, case, LONG)
        assert run.recovery.recovered, (master, run.recovery.reason)
        # to one sample: in samples (libcosim's sample time is on its nanosecond clock)
        assert abs(settle_sample(run) - settle_sample(ref)) <= 1, (master, run.recovery.settle_time,
                                                                    ref.recovery.settle_time)


# ---------------------------------------------------------------------------------------------
# The command line

def _rows(out: str) -> dict:
    return {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  ")}


def test_cli_verify_master_prints_the_same_report(lqr_file, capsys):
    """verify --master ssp prints verify's report: the same rows, the settle time within one
    sample; a scenario the master cannot apply is said so, not counted lost."""
    from pyfmu.cli import main
    base = ["verify", str(lqr_file), "--wingbeats", "30", "--scenario"]
    assert main(base + ["pitch40"]) == 0
    ours = capsys.readouterr().out
    assert main(base + ["pitch40", "--master", "ssp"]) == 0
    ssp = capsys.readouterr().out
    a, b = _rows(ours)["pitch40"], _rows(ssp)["pitch40"]
    T = load_controller(lqr_file).sample_time
    assert abs(float(a[0]) - float(b[0])) <= T * 1e3 + 0.1        # settle [ms], printed to 0.1 ms
    assert len(a) == len(b) and a[-2:] == b[-2:]                   # the same columns, unit, clipped
    assert "master ssp" in ssp.splitlines()[0] and ssp.splitlines()[1] == ours.splitlines()[1]
    assert main(base[:3] + ["2", "--scenario", "yaw_torque_sine", "--master", "ssp"]) == 0
    sine = capsys.readouterr().out
    assert "not run" in sine and "dist_torque_z" in sine and "1 not run by master ssp" in sine
    with pytest.raises(SystemExit) as bad:
        main(base[:2] + ["--master", "simulink"])
    assert bad.value.code == 2 and "--master" in capsys.readouterr().err


@needs_container
def test_cli_export_writes_the_closed_loop(lqr_file, tmp_path):
    done = subprocess.run([sys.executable, "-m", "pyfmu.cli", "export", str(lqr_file), "--out", str(tmp_path),
                           "--set", "theta_start=0.698"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == str(tmp_path / "Controller.fmu")
    assert (tmp_path / "ClosedLoop.ssp").is_file() and (tmp_path / "ClosedLoop.fmu").is_file()
    assert read_parameter_set(tmp_path / "ClosedLoop.ssp")["theta_start"] == 0.698
    start = {v.name: v.start for v in model_description(tmp_path / "ClosedLoop.fmu").modelVariables}
    assert float(start["insecthover.theta_start"]) == 0.698
