"""Controller.fmu's binaries, FMI 2.0 and 3.0, built like the plant's: by CMake (the FMU's own
sources/CMakeLists.txt rebuilds it without Python), cross-built for win64 with mingw-w64 and run
under Wine, under valgrind and under ASan+UBSan.  One plain C master (tests/controller_driver.c,
loading the binary at run time) drives every path: steps, FMU states, serialization, a damaged
buffer, reset, a refused NaN.  Skips with the reason where gcc, mingw-w64, Wine or valgrind is
absent (apt-get install gcc-mingw-w64-x86-64 wine64 valgrind)."""
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from design.export import PLATFORMS, export_controller
from design.lqr import lqr

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
GCC = shutil.which("gcc")
MINGW = shutil.which("x86_64-w64-mingw32-gcc")
WINE = shutil.which("wine64") or shutil.which("wine") or next(
    (p for p in ("/usr/lib/wine/wine64", "/usr/lib/wine/wine") if os.access(p, os.X_OK)), None)
VALGRIND = shutil.which("valgrind")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not found")
VERSIONS = pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])


@pytest.fixture(scope="module")
def lqr_file(sampled_plant, tmp_path_factory):
    c = lqr(sampled_plant, sampled_plant.sample_time, delay=5e-3)
    c.species = "drosophila"
    return c.save(tmp_path_factory.mktemp("lqr-builds") / "lqr.json")


def unzip(fmu, where):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return Path(where)


def driver_arguments(fmu):
    md = read_model_description(str(fmu))
    n_in = sum(v.causality == "input" for v in md.modelVariables)
    n_out = sum(v.causality == "output" for v in md.modelVariables)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = sorted(v.valueReference for v in md.modelVariables if v.causality == "input")
    outputs = sorted(v.valueReference for v in md.modelVariables if v.causality == "output")
    assert inputs == list(range(n_in)) and outputs == list(range(n_in, n_in + n_out))   # the driver's layout
    T = next(v.start for v in md.modelVariables if v.name == "sample_time")
    return [md.guid, str(n_in), str(n_out), str(vr["delay"]), str(T)]


def compile_driver(compiler, version, include, exe, extra=()):
    flags = ["-DFMI3"] if version == 3 else []
    libs = [] if compiler == MINGW else ["-ldl"]
    out = subprocess.run([compiler, "-std=c99", "-O1", "-g", "-Wall", "-Wextra", *flags, *extra, "-I", str(include),
                          str(TESTS / "controller_driver.c"), "-o", str(exe), *libs, "-lm"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    return exe


def run_driver(exe, library, fmu, prefix=(), env=None):
    run = subprocess.run([*prefix, str(exe), str(library), *driver_arguments(fmu)], capture_output=True, text=True,
                         timeout=600, env=env)
    return run


def outputs_of(run):
    rows = np.loadtxt(run.stdout.splitlines(), ndmin=2)
    assert rows.shape[0] == 65 and np.all(np.isfinite(rows))
    assert np.array_equal(rows[64], rows[30]), "the restored FMU state's outputs differ from those it was taken at"
    return rows


@pytest.fixture(scope="module")
def exported(lqr_file, tmp_path_factory):
    """{version: (Controller.fmu, unzipped directory)}."""
    out = {}
    for v in (2, 3):
        fmu = export_controller(lqr_file, tmp_path_factory.mktemp(f"exp{v}"), fmi_version=v)
        out[v] = fmu, unzip(fmu, tmp_path_factory.mktemp(f"unz{v}"))
    return out


@needs_gcc
def test_fmi2_and_fmi3_binaries_give_the_same_numbers(exported, tmp_path):
    """The C master's whole life (64 steps, FMU states, serialization, reset) through the FMI 2
    and the FMI 3 binary: the same outputs, bit for bit, and they move."""
    rows = {}
    for v, (fmu, d) in exported.items():
        exe = compile_driver(GCC, v, d / "sources", tmp_path / f"driver{v}")
        run = run_driver(exe, d / "binaries" / PLATFORMS[v][0] / "Controller.so", fmu)
        assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
        rows[v] = outputs_of(run)
    assert np.array_equal(rows[2], rows[3])
    assert np.ptp(rows[2][:, 1:], axis=0).max() > 0


@VERSIONS
def test_cmake_rebuilds_the_fmu_from_its_sources(exported, version, tmp_path):
    """`unzip Controller.fmu -d ctl && cmake -S ctl/sources -B build && cmake --build build`
    (no Python): build/Controller.fmu validates, has the same modelDescription.xml, and its
    binary gives the exported binary's outputs bit for bit."""
    fmu, d = exported[version]
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(d / "sources"), "-B", str(build)], ["cmake", "--build", str(build)]):
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    rebuilt = build / "Controller.fmu"
    assert validate_fmu(str(rebuilt)) == []
    with zipfile.ZipFile(fmu) as a, zipfile.ZipFile(rebuilt) as b:
        assert a.read("modelDescription.xml") == b.read("modelDescription.xml")
        assert sorted(n for n in a.namelist() if not n.endswith("/")) == sorted(n for n in b.namelist()
                                                                               if not n.endswith("/"))
    if GCC is None:
        return
    r = unzip(rebuilt, tmp_path / "rebuilt")
    exe = compile_driver(GCC, version, d / "sources", tmp_path / "driver")
    so = f"binaries/{PLATFORMS[version][0]}/Controller.so"
    a, b = run_driver(exe, d / so, fmu), run_driver(exe, r / so, rebuilt)
    assert a.returncode == b.returncode == 0, (a.stderr[-2000:], b.stderr[-2000:])
    assert a.stdout == b.stdout


def test_cmake_outside_an_exported_fmu_says_what_to_configure(tmp_path):
    """Configured on fmu_src/controller itself (no generated controller_variables.h), CMake stops
    with a message that names the missing file and the way to get it."""
    done = subprocess.run(["cmake", "-S", str(ROOT / "fmu_src" / "controller"), "-B", str(tmp_path / "b")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "controller_variables.h is missing" in done.stderr and "hoverfmu export" in done.stderr, done.stderr


@pytest.mark.skipif(MINGW is None, reason="mingw-w64 not installed (apt-get install gcc-mingw-w64-x86-64)")
@pytest.mark.skipif(WINE is None, reason="Wine not installed (apt-get install wine64)")
@VERSIONS
def test_win64_under_wine_equals_linux64(lqr_file, version, tmp_path):
    """`export --win64`: the FMU carries both binaries and validates; the C master's whole life
    through the DLL under Wine gives the .so's outputs to 1e-12 of their range (other libm, the
    same law)."""
    fmu = export_controller(lqr_file, tmp_path / "out", fmi_version=version, win64=True)
    assert validate_fmu(str(fmu)) == []
    d = unzip(fmu, tmp_path / "fmu")
    linux, windows = PLATFORMS[version]
    so, dll = d / "binaries" / linux / "Controller.so", d / "binaries" / windows / "Controller.dll"
    assert so.is_file() and dll.is_file()
    native = compile_driver(GCC, version, d / "sources", tmp_path / "driver")
    exe = compile_driver(MINGW, version, d / "sources", tmp_path / "driver.exe", extra=["-static"])
    a = run_driver(native, so, fmu)
    assert a.returncode == 0, a.stderr[-2000:]
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(Path.home() / ".wine-insecthover"))
    b = run_driver(exe, dll, fmu, prefix=[WINE], env=env)
    assert b.returncode == 0, (b.returncode, b.stderr[-2000:])
    x, y = outputs_of(a), outputs_of(b)
    scale = np.max(np.abs(x), axis=0)
    assert np.all(scale > 0)
    assert np.all(np.abs(x - y) <= 1e-12 * scale), np.max(np.abs(x - y) / scale, axis=0)


def test_win64_without_mingw_is_refused_by_name(lqr_file, tmp_path, monkeypatch):
    """Where mingw-w64 is absent, `--win64` fails with a BuildError naming the compiler."""
    from pyfmu.build import BuildError
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if "mingw" in name else real_which(name, *a, **k))
    with pytest.raises(BuildError, match="x86_64-w64-mingw32-gcc"):
        export_controller(lqr_file, tmp_path, win64=True)


@pytest.mark.skipif(GCC is None or VALGRIND is None, reason="gcc or valgrind not found (apt-get install valgrind)")
@VERSIONS
def test_valgrind_memcheck_and_leaks(exported, version, tmp_path):
    """The C master's whole life under valgrind: no invalid access, no uninitialized value
    used, no leak (the FMU state left to FreeInstance is freed there)."""
    fmu, d = exported[version]
    exe = compile_driver(GCC, version, d / "sources", tmp_path / "driver")
    run = run_driver(exe, d / "binaries" / PLATFORMS[version][0] / "Controller.so", fmu,
                     prefix=[VALGRIND, "--leak-check=full", "--errors-for-leak-kinds=all", "--error-exitcode=9"])
    assert run.returncode == 0, run.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in run.stderr and "All heap blocks were freed" in run.stderr, run.stderr[-3000:]
    outputs_of(run)


@needs_gcc
@VERSIONS
def test_under_address_and_undefined_behaviour_sanitizers(lqr_file, exported, version, tmp_path):
    """The ASan+UBSan binary (export sanitize=True, CMake's CONTROLLER_SANITIZE) under the C
    master built with the sanitizers too: no report, leaks checked, the plain binary's numbers."""
    fmu = export_controller(lqr_file, tmp_path / "asan", fmi_version=version, sanitize=True)
    d = unzip(fmu, tmp_path / "fmu")
    flags = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer"]
    exe = compile_driver(GCC, version, d / "sources", tmp_path / "driver", extra=flags)
    probe = subprocess.run([str(exe)], capture_output=True, text=True)
    if "AddressSanitizer" in probe.stderr and "unexpected" in probe.stderr:
        pytest.skip(f"AddressSanitizer cannot run here: {probe.stderr[-300:]}")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    run = run_driver(exe, d / "binaries" / PLATFORMS[version][0] / "Controller.so", fmu, env=env)
    assert "AddressSanitizer" not in run.stderr and "runtime error" not in run.stderr, run.stderr[-4000:]
    assert run.returncode == 0, (run.returncode, run.stderr[-4000:])
    plain, p = exported[version]
    ref = run_driver(compile_driver(GCC, version, p / "sources", tmp_path / "driver-plain"),
                     p / "binaries" / PLATFORMS[version][0] / "Controller.so", plain)
    assert np.array_equal(outputs_of(run), outputs_of(ref))
