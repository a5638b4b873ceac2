"""The FMU against the standard: validators, ModelStructure, exports, sources, CS vs ME."""
import re
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from pyfmu import build_fmu, simulate
from pyfmu.simulate import BODY_STATES


def model_description_xml(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_fmpy_validate(fmu):
    """fmpy.validation.validate_fmu reports no problem."""
    assert validate_fmu(str(fmu)) == []


def test_fmutool_check(fmu):
    """FMU Manipulation Toolbox: compliant, no semantic error."""
    exe = shutil.which("fmutool")
    assert exe, "fmutool (fmu-manipulation-toolbox, a test dependency) is not installed"
    out = subprocess.run([exe, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "seems to be compliant with FMI-2.0" in text, text
    assert "No semantic error" in text, text
    assert "ERROR" not in text.upper().replace("NO SEMANTIC ERROR", ""), text


def test_model_structure(fmu):
    """Outputs are exactly the causality-output variables; Derivatives exactly the variables with
    a derivative attribute, each pointing at a state; 1-based indices; every unit declared."""
    root = model_description_xml(fmu)
    svs = root.find("ModelVariables").findall("ScalarVariable")
    ms = root.find("ModelStructure")
    assert [c.tag for c in ms] == ["Outputs", "Derivatives", "InitialUnknowns"]
    outputs = [int(u.get("index")) for u in ms.find("Outputs")]
    assert outputs == [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"]
    derivs = [int(u.get("index")) for u in ms.find("Derivatives")]
    with_der = [i + 1 for i, sv in enumerate(svs) if sv[0].get("derivative") is not None]
    assert derivs == with_der and len(derivs) == 29
    for i in derivs:
        state = svs[int(svs[i - 1][0].get("derivative")) - 1]
        assert svs[i - 1].get("name") == f"der({state.get('name')})"
    declared = {u.get("name") for u in root.find("UnitDefinitions")}
    used = {sv[0].get("unit") for sv in svs if sv[0].get("unit")}
    assert used <= declared
    assert root.get("variableNamingConvention") == "flat"
    for sv in svs:
        assert sv.get("description"), sv.get("name")


def test_interface_names(fmu):
    """The names of DESIGN.md's interface table exist with their causality and unit."""
    root = model_description_xml(fmu)
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    table = {
        "input": (["frequency"], "Hz"),
        "input_rad": ([f"{k}_{s}" for k in ("stroke_amplitude", "stroke_offset", "aoa_down", "aoa_up")
                       for s in ("left", "right")], "rad"),
        "input_N": (["dist_force_x", "dist_force_y", "dist_force_z"], "N"),
        "input_Nm": (["dist_torque_x", "dist_torque_y", "dist_torque_z"], "N.m"),
        "output_m": (["x", "y", "z"], "m"),
        "output_ms": (["u", "v", "w"], "m/s"),
        "output_rad": (["phi", "theta", "psi", "stroke_angle_left", "stroke_angle_right", "aoa_left", "aoa_right"], "rad"),
        "output_rads": (["p", "q", "r"], "rad/s"),
        "output_N": (["aero_force_x", "aero_force_y", "aero_force_z"], "N"),
        "output_Nm": (["aero_torque_x", "aero_torque_y", "aero_torque_z"], "N.m"),
    }
    for key, (names, unit) in table.items():
        causality = key.split("_")[0]
        for n in names:
            assert by_name[n].get("causality") == causality, n
            assert by_name[n][0].get("unit") == unit, n
    for n in ["mass", "wing_length", "mean_chord", "hinge_height", "Ixx", "Iyy", "Izz", "Ixz",
              "air_density", "gravity", "rotation_duration", "tethered"]:
        assert by_name[n].get("causality") == "parameter", n
    for n in BODY_STATES:   # calculated from the operating-point parameters
        assert by_name[n].get("initial") == "calculated", n
        assert by_name[n][0].get("start") is None, n
        start = by_name[f"{n}_start"]
        assert start.get("causality") == "parameter" and start.get("variability") == "fixed", n
        assert start[0].get("unit") == by_name[n][0].get("unit"), n


def test_only_fmi2_symbols_exported(fmu, tmp_path):
    """The binary exports the fmi2* functions and nothing else."""
    with zipfile.ZipFile(fmu) as z:
        so = tmp_path / "InsectHover.so"
        so.write_bytes(z.read("binaries/linux64/InsectHover.so"))
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    names = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert names and all(n.startswith("fmi2") for n in names), names
    assert len([n for n in names if n.startswith("fmi2")]) == 44


def test_sources_compile_standalone(fmu, tmp_path):
    """The sources in the FMU compile on their own into a binary with the same exports."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
    files = [f.get("name") for f in model_description_xml(fmu).find("CoSimulation/SourceFiles")]
    src = tmp_path / "sources"
    so = tmp_path / "rebuilt.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-I", str(src),
                    *[str(src / f) for f in files], "-o", str(so), "-lm"], check=True)
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    assert "fmi2DoStep" in out and "fmi2GetDerivatives" in out


def test_plain_cmake_build_equals_species_build(fmu, tmp_path):
    """`cmake -S fmu_src -B build && cmake --build build` (no Python) gives an FMU whose start
    values equal those of the Drosophila species file."""
    root = Path(__file__).resolve().parent.parent
    b = tmp_path / "b"
    subprocess.run(["cmake", "-S", str(root / "fmu_src"), "-B", str(b)], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(b)], check=True, capture_output=True)
    plain = b / "InsectHover.fmu"
    assert plain.is_file()
    assert validate_fmu(str(plain)) == []

    def starts(f):
        return {sv.get("name"): float(sv[0].get("start")) if sv[0].tag == "Real" else sv[0].get("start")
                for sv in model_description_xml(f).find("ModelVariables") if sv[0].get("start") is not None}
    a, b_ = starts(fmu), starts(plain)
    assert a.keys() == b_.keys()
    for k in a:
        if isinstance(a[k], float):
            assert a[k] == pytest.approx(b_[k], rel=1e-12, abs=0), k
        else:
            assert a[k] == b_[k], k


def test_guid_changes_with_species(tmp_path, species):
    """A different set of start values is a different build: a different GUID."""
    toml = species.path.read_text().replace("value = 0.96e-6", "value = 1.10e-6", 1)
    other = tmp_path / "heavyfly.toml"
    other.write_text(toml)
    fmu_b = build_fmu(other, tmp_path / "out")
    fmu_a = build_fmu(species)
    ga, gb = model_description_xml(fmu_a).get("guid"), model_description_xml(fmu_b).get("guid")
    assert re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}\}", ga)
    assert ga != gb
    mass = [sv for sv in model_description_xml(fmu_b).find("ModelVariables") if sv.get("name") == "mass"][0]
    assert float(mass[0].get("start")) == 1.10e-6


def test_cs_and_me_agree(fmu, species):
    """20 wingbeats of free flight from a perturbed hover: CS (its Runge-Kutta steps, fine) and ME (CVode,
    tight tolerance) agree to 1e-6 relative to each state's range."""
    stop = 20 / species.frequency
    initial = {"u": 0.02, "w": -0.01, "q": 5.0, "p": -3.0, "v": 0.01, "phi": 0.05}
    kw = dict(output_interval=stop / 400, initial=initial)
    cs = simulate(fmu, stop, interface="cs", steps_per_wingbeat=1024, **kw)
    me = simulate(fmu, stop, interface="me", relative_tolerance=1e-10, **kw)
    assert np.allclose(cs["time"], me["time"])
    for name in BODY_STATES:
        scale = np.max(np.abs(cs[name]))
        assert scale > 0, name
        err = np.max(np.abs(cs[name] - me[name])) / scale
        assert err < 1e-6, f"{name}: relative difference {err:.2e}"


def test_cs_converges_with_internal_step(fmu, species):
    """CS results converge as the internal step shrinks.  The quasi-steady force ~ |V| V is not
    smooth where an element's velocity passes zero (at stroke reversal), so the order is below
    the methods' (3 near the reversals, 6 between them); the test asks for steady convergence to a 8192-step
    reference."""
    stop = 20 / species.frequency
    kw = dict(output_interval=stop / 20, initial={"u": 0.02, "q": 5.0})
    ref = simulate(fmu, stop, steps_per_wingbeat=8192, **kw)

    def error(n):
        run = simulate(fmu, stop, steps_per_wingbeat=n, **kw)
        return max(np.max(np.abs(run[s] - ref[s])) / np.max(np.abs(ref[s]))
                   for s in BODY_STATES if np.max(np.abs(ref[s])) > 0)

    err = {n: error(n) for n in (32, 64, 256, 1024)}
    assert err[64] < err[32] / 4 and err[256] < err[64] / 10 and err[1024] < err[256] / 4, err
    assert err[1024] < 1e-7, err


@pytest.mark.parametrize("initial", [{"u": 0.01, "q": 2.0}, {}], ids=["perturbed", "from-rest"])
def test_cs_default_steps_reach_1e6(fmu, species, initial):
    """At the default steps_per_wingbeat, 20 wingbeats of free flight (perturbed, as
    bench/bench_fmu.py, and from rest) stay within 1e-6 (relative to each state's range) of a
    4096-step run: the phase-aligned, graded RK3 and order-6 steps of docs/model.md
    ("Integration")."""
    stop = 20 / species.frequency
    kw = dict(output_interval=stop / 20, initial=initial)
    ref = simulate(fmu, stop, steps_per_wingbeat=4096, **kw)
    run = simulate(fmu, stop, **kw)
    err = max(np.max(np.abs(run[s] - ref[s])) / np.max(np.abs(ref[s]))
              for s in BODY_STATES if np.max(np.abs(ref[s])) > 0)
    assert err < 1e-6, err


def test_variable_communication_steps(fmu, species):
    """Irregular communication steps give the same trajectory as regular ones (to the integrator's error)."""
    from fmpy import extract, instantiate_fmu, read_model_description
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))

    def run(steps):
        inst = instantiate_fmu(unzip, md, fmi_type="CoSimulation")
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        inst.setReal([vr["u_start"], vr["q_start"]], [0.02, 5.0])
        inst.setInteger([vr["steps_per_wingbeat"]], [512])
        inst.exitInitializationMode()
        t = 0.0
        for h in steps:
            inst.doStep(t, h)
            t += h
        out = np.array(inst.getReal([vr[s] for s in BODY_STATES]))
        inst.terminate()
        inst.freeInstance()
        return out

    total = 10 / species.frequency
    regular = run([total / 40] * 40)
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.uniform(0, total, 57))
    irregular = run(np.diff(np.concatenate([[0.0], cuts, [total]])))
    assert np.allclose(irregular, regular, rtol=1e-7, atol=1e-12)


def test_guid_mismatch_is_refused(fmu):
    """fmi2Instantiate compares the GUID it is given with its own and refuses another one."""
    import fmi_driver
    with pytest.raises(RuntimeError, match="GUID .*does not match"):
        fmi_driver.instantiate(fmu, "CS", guid="{00000000-0000-0000-0000-000000000000}")
