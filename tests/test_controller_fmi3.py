"""Controller.fmu in FMI 3.0 (`hoverfmu export --fmi 3`): the same controller_law.c and glue
as FMI 2.0 behind fmi3Functions.c.  It passes FMPy's validation and `fmutool -check`, has the
FMI 2 variables (names, value references, causality, variability, start values) plus the
independent time, gives the FMI 2 controller's outputs bit for bit under the same calls, and,
flown with the FMI 3 plant, gives the FMI 2 closed loop bit for bit and verify's recovery."""
import math
import shutil
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from design.export import export_controller
from design.recovery import assess
from design.verify import SCENARIOS, SUBSTEPS, controller_reference, simulate_closed_loop
from pyfmu.simulate import BODY_STATES, operating_point

WINGBEATS = 60


@pytest.fixture(scope="module")
def controllers(lqr_file, tmp_path_factory):
    """{2: FMI 2 Controller.fmu, 3: FMI 3 Controller.fmu} of the same file."""
    return {v: export_controller(lqr_file, tmp_path_factory.mktemp(f"ctl{v}"), fmi_version=v) for v in (2, 3)}


@pytest.fixture(scope="module")
def plant3():
    from pyfmu import build_fmu
    return build_fmu(fmi_version=3)


class Slave:
    """One Co-Simulation instance of an FMI 2 or FMI 3 FMU through FMPy, by variable name."""

    def __init__(self, path, name, log=None):
        self.md = read_model_description(str(path))
        self.version = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        kind = FMU3Slave if self.version == 3 else FMU2Slave
        self.fmu = kind(guid=self.md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if self.version == 3:
            self.fmu.instantiate(logMessage=log)
        else:
            self.fmu.instantiate()

    def enter_initialization(self, start=0.0):
        if self.version == 3:
            self.fmu.enterInitializationMode(startTime=start)
        else:
            self.fmu.setupExperiment(startTime=start)
            self.fmu.enterInitializationMode()

    def set(self, names, values):
        f = self.fmu.setFloat64 if self.version == 3 else self.fmu.setReal
        f([self.vr[n] for n in names], [float(x) for x in values])

    def get(self, names):
        f = self.fmu.getFloat64 if self.version == 3 else self.fmu.getReal
        return np.array(f([self.vr[n] for n in names]))

    def step(self, t, h):
        self.fmu.doStep(t, h)

    def close(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


def variables(path):
    """{name: (value reference, causality, variability, initial, start)} from modelDescription.xml."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for v in root.find("ModelVariables"):
        start = (v[0] if len(v) else v).get("start")
        out[v.get("name")] = (int(v.get("valueReference")), v.get("causality"), v.get("variability"),
                              v.get("initial"), None if start is None else float(start))
    return root, out


def test_fmi3_controller_validates(controllers):
    """FMPy's validation and FMU Manipulation Toolbox's check accept the FMI 3.0 Controller.fmu."""
    fmu = controllers[3]
    assert validate_fmu(str(fmu)) == []
    exe = shutil.which("fmutool")
    if exe is None:
        pytest.skip("fmutool (pip fmu-manipulation-toolbox) not installed")
    done = subprocess.run([exe, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert "seems to be compliant with FMI-3.0" in text and "No semantic error" in text, text


def test_fmi3_has_the_fmi2_variables(controllers):
    """Every FMI 2 variable is in FMI 3 with the same value reference, causality, variability,
    initial and start; FMI 3 adds only the independent time; Co-Simulation only; the binary
    and the sources where FMI 3 puts them."""
    root2, v2 = variables(controllers[2])
    root3, v3 = variables(controllers[3])
    assert root3.get("fmiVersion") == "3.0" and root3.get("instantiationToken") != root2.get("guid")
    assert set(v3) - set(v2) == {"time"} and set(v2) <= set(v3)
    assert v3["time"][1] == "independent" and v3["time"][0] not in {v[0] for v in v2.values()}
    for name, attrs in v2.items():
        assert v3[name] == attrs, name
    assert root3.find("ModelExchange") is None and root3.find("CoSimulation").get("modelIdentifier") == "Controller"
    with zipfile.ZipFile(controllers[3]) as z:
        names = z.namelist()
    assert "binaries/x86_64-linux/Controller.so" in names and "sources/buildDescription.xml" in names
    assert "sources/fmi3Functions.c" in names and "sources/fmi2Functions.c" not in names


def test_fmi3_outputs_equal_fmi2_bit_for_bit(controllers):
    """The same random inputs at irregular communication points (steps of T/8, T/3, 2.5 T and
    T/8 again: samples on and off the points, one step over several sample times), then an FMU
    state restored and read with other inputs: the FMI 3 outputs equal FMI 2's bit for bit,
    and they move; FMI 3's time reads the last communication point."""
    runs = {}
    for version, path in controllers.items():
        s = Slave(path, f"c{version}")
        ins = [v.name for v in s.md.modelVariables if v.causality == "input"]
        outs = [v.name for v in s.md.modelVariables if v.causality == "output"]
        T = float(next(v.start for v in s.md.modelVariables if v.name == "sample_time"))
        rng = np.random.default_rng(3)
        steps = [T / 8] * 40 + [T / 3] * 9 + [2.5 * T] * 2 + [T / 8] * 24
        s.enter_initialization()
        s.fmu.exitInitializationMode()
        got, t = [], 0.0
        for k, h in enumerate(steps):
            s.set(ins, 0.05 * rng.standard_normal(len(ins)))
            got.append(s.get(outs))
            if k == 50:
                state = s.fmu.getFMUState()
            s.step(t, h)
            t += h
        if version == 3:            # the independent time at its own value reference (model.h's MODEL_TIME_VR)
            assert s.get(["time"])[0] == t
        s.fmu.setFMUState(state)    # back to before step 50
        s.fmu.freeFMUState(state)
        rng2 = np.random.default_rng(4)
        again = []
        for h in [T / 8] * 8:
            s.set(ins, 0.05 * rng2.standard_normal(len(ins)))
            again.append(s.get(outs))
        s.close()
        runs[version] = np.array(got), np.array(again)
    for a, b in zip(runs[2], runs[3]):
        assert a.shape == b.shape and np.array_equal(a, b)
    got = runs[2][0]
    assert np.all(np.isfinite(got)) and np.ptp(got[:, 1:], axis=0).max() > 0


def fly(plant_fmu, ctl_fmu, ctrl, perturbation, wingbeats, substeps=SUBSTEPS):
    """Plant and controller (FMI 2 or 3, each) in a plain loop at step T/substeps: at each
    communication point the plant's outputs go to the controller's inputs of the same names,
    the controller's outputs to the plant's inputs, then both step.  The body-state deviations
    from the controller's reference at the samples."""
    plant, ctl = Slave(plant_fmu, "plant"), Slave(ctl_fmu, "controller")
    c_in = [v.name for v in ctl.md.modelVariables if v.causality == "input"]
    c_out = [v.name for v in ctl.md.modelVariables if v.causality == "output"]
    ref = controller_reference(ctrl)
    T = ctrl.sample_time
    h = T / substeps
    xs = []
    try:
        for s in (plant, ctl):
            s.enter_initialization()
        plant.set(list(ctrl.trim_inputs), list(ctrl.trim_inputs.values()))
        start = {**ref, **{k: ref[k] + v for k, v in perturbation.items()}}
        if ctrl.sampling_phase:
            start["wing_phase"] = 2 * math.pi * ctrl.sampling_phase
        start = operating_point(start)
        plant.set(list(start), list(start.values()))
        for s in (plant, ctl):
            s.fmu.exitInitializationMode()
        for n in range(wingbeats * substeps + 1):
            if n % substeps == 0:
                xs.append(plant.get(BODY_STATES) - np.array([ref[s] for s in BODY_STATES]))
            if n == wingbeats * substeps:
                break
            ctl.set(c_in, plant.get(c_in))
            plant.set(c_out, ctl.get(c_out))
            plant.step(n * h, h)
            ctl.step(n * h, h)
    finally:
        plant.close()
        ctl.close()
    xs = np.array(xs)
    return T * np.arange(len(xs)), {s: xs[:, i] for i, s in enumerate(BODY_STATES)}


def test_fmi3_closed_loop_flies_like_fmi2(lqr_file, controllers, fmu, plant3):
    """Pitch 40 deg with the file's 5 ms delay: the FMI 3 plant with the FMI 3 controller gives
    the FMI 2 pair's body states bit for bit at every sample, and verify's settle time to one
    sample (docs/controller_fmu.md, "The schedule")."""
    from design.controller import load_controller
    ctrl = load_controller(lqr_file)
    t2, x2 = fly(fmu, controllers[2], ctrl, SCENARIOS["pitch40"], WINGBEATS)
    t3, x3 = fly(plant3, controllers[3], ctrl, SCENARIOS["pitch40"], WINGBEATS)
    for s in BODY_STATES:
        assert np.array_equal(x2[s], x3[s]), s
    run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SCENARIOS["pitch40"], wingbeats=WINGBEATS)
    rec = assess(t3, x3)
    assert run.recovery.recovered and rec.recovered, (run.recovery.reason, rec.reason)
    assert abs(rec.settle_time - run.recovery.settle_time) <= ctrl.sample_time * (1 + 1e-9)
    assert abs(x3["theta"][0] - SCENARIOS["pitch40"]["theta"]) < 1e-12


def test_fmi3_delay_on_a_step_matches_verify_to_1e6(lqr_file, fmu, plant3, tmp_path):
    """With the delay a whole number of communication steps (17 T/16) the FMI 3 pair gives
    verify's body states to 1e-6 at every sample: the command released after the delay."""
    from design.controller import load_controller
    ctrl = load_controller(lqr_file)
    ctrl.delay = 17 * ctrl.sample_time / SUBSTEPS
    ctl = export_controller(lqr_file, tmp_path, {"delay": ctrl.delay}, fmi_version=3)
    wingbeats = 20
    run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SCENARIOS["pitch40"], wingbeats=wingbeats)
    _, states = fly(plant3, ctl, ctrl, SCENARIOS["pitch40"], wingbeats)
    for s in BODY_STATES:
        np.testing.assert_allclose(states[s], run.states[s], rtol=0, atol=1e-6, err_msg=s)


def test_fmi3_model_exchange_refused(controllers):
    """Co-Simulation only: fmi3InstantiateModelExchange returns NULL and says why."""
    from fmpy.fmi3 import FMU3Model
    md = read_model_description(str(controllers[3]))
    model = FMU3Model(guid=md.guid, unzipDirectory=extract(str(controllers[3])), modelIdentifier="Controller",
                      instanceName="me")
    messages = []
    try:
        with pytest.raises(Exception, match="instantiate"):
            model.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
        assert any("Co-Simulation only" in m for m in messages), messages
    finally:
        model.freeLibrary()


def test_fmi3_bad_parameters_refused_with_their_names(controllers):
    """fmi3SetFloat64 refuses a NaN delay naming it (fmi3Error); an inadmissible sampling_phase
    is refused by fmi3ExitInitializationMode, naming it."""
    messages = []

    def log(env, status, category, message):
        messages.append(message.decode())

    s = Slave(controllers[3], "bad", log)
    try:
        s.enter_initialization()
        with pytest.raises(FMICallException):
            s.set(["delay"], [math.nan])
        assert any("delay" in m for m in messages), messages
        s.fmu.reset()
        messages.clear()
        s.enter_initialization()
        s.set(["sampling_phase"], [1.0])
        with pytest.raises(FMICallException):
            s.fmu.exitInitializationMode()
        assert any("sampling_phase" in m for m in messages), messages
    finally:
        s.fmu.freeInstance()


def test_cli_export_fmi3(lqr_file, tmp_path):
    """`hoverfmu export --fmi 3`: the last line is the path of an FMI 3.0 Controller.fmu with
    the --set value as start value."""
    done = subprocess.run([sys.executable, "-m", "pyfmu.cli", "export", str(lqr_file), "--out", str(tmp_path),
                           "--fmi", "3", "--set", "delay=0.004"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    path = done.stdout.strip().splitlines()[-1]
    assert path == str(tmp_path / "Controller.fmu")
    _, v = variables(path)
    assert v["delay"][4] == 0.004 and "time" in v


def test_fmpy_simulate_fmu_holds_the_trim_at_the_reference(controllers):
    """FMPy's own master (fmpy.simulate_fmu, its default inputs: the start values, i.e. the
    reference): the deviation is zero, so each command is its trim exactly, in FMI 2 and 3."""
    from fmpy import simulate_fmu
    results = {}
    for version, path in controllers.items():
        md = read_model_description(str(path))
        start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
        T = start["sample_time"]
        res = simulate_fmu(str(path), stop_time=10 * T, output_interval=T / 4)
        outs = [v.name for v in md.modelVariables if v.causality == "output"]
        trim_names = ["frequency"] + [f"trim[{i + 1}]" for i in range(len(outs) - 1)]
        for name, trim in zip(outs, trim_names):
            want = start["trim_frequency"] if name == "frequency" else start[trim]
            assert np.all(res[name] == want), (version, name)
        results[version] = res
    assert np.array_equal(results[2]["time"], results[3]["time"]) and len(results[2]["time"]) == 41


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_listed_sources_build_a_binary_with_the_plants_exports(controllers, fmu, plant3, version, tmp_path):
    """The C files the FMU lists (FMI 2: <SourceFiles>, FMI 3: sources/buildDescription.xml)
    compile alone with plain gcc into a binary that exports exactly the plant's FMI functions
    of that version (every function of the interface, nothing else)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    path = controllers[version]
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path / "fmu")
        if version == 3:
            listed = ET.fromstring(z.read("sources/buildDescription.xml")).iter("SourceFile")
        else:
            listed = ET.fromstring(z.read("modelDescription.xml")).find("CoSimulation/SourceFiles")
        files = [f.get("name") for f in listed]
    src = tmp_path / "fmu" / "sources"
    so = tmp_path / "rebuilt.so"
    subprocess.run([gcc, "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra",
                    "-Wno-unused-parameter", "-Werror", "-I", str(src), *[str(src / f) for f in files], "-o", str(so),
                    "-lm"], check=True, capture_output=True)

    def exports(binary):
        out = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                             check=True).stdout
        return {line.split()[-1] for line in out.splitlines() if line.strip()}

    with zipfile.ZipFile(fmu if version == 2 else plant3) as z:
        plant_so = tmp_path / "plant.so"
        plant_so.write_bytes(z.read(f"binaries/{'linux64' if version == 2 else 'x86_64-linux'}/InsectHover.so"))
    names = exports(so)
    assert names and names == exports(plant_so)
    assert all(n.startswith(f"fmi{version}") for n in names)
