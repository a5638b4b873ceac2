"""The controller file in the plain-C law's form (fmu_src/controller/controller_law.h).

Both kinds of controller file become one discrete law on the deviation e = y - reference:
    v = C w + D e (each v_i within +-virtual_limit_i),   u_ask = trim + mixer v,
    u = u_ask clipped to the input limits,               w_next = A w + B e + G v + AW (u - u_ask)
State feedback: C = -K_internal, D = -K_virtual, A = F_internal, B = H_internal, G = G_internal,
AW = anti_windup (or 0).  Output feedback: C = Cc, D = Dc, A = Ac, B = Bc, G = 0, AW = anti_windup (or 0), no
virtual limits.  ``law_arrays`` gives these arrays (SI), checked against the C law's maximum
dimensions (``MAX_DIMENSIONS``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .controller import ControllerError, OutputFeedback, StateFeedback

# the fixed sizes of controller_law.h (CTL_MAX_*): the FMU's parameter arrays have these
MAX_DIMENSIONS = {"states": 12, "inputs": 9, "virtual": 9, "internal": 40}
MAX_PENDING = 16


def law_arrays(controller: StateFeedback | OutputFeedback) -> dict:
    """{name: value} of the law's dimensions, scalars and matrices (NumPy arrays, SI) from a
    loaded controller; ControllerError names the dimension that exceeds the C law's maximum."""
    ns, nv, nu, nw = (len(controller.states), len(controller.virtual), len(controller.inputs),
                      controller.n_internal)
    for what, n in (("states", ns), ("virtual", nv), ("inputs", nu), ("internal", nw)):
        if n > MAX_DIMENSIONS[what]:
            raise ControllerError(f"controller {controller.design}: {n} {what}, more than the C law's maximum "
                                  f"{MAX_DIMENSIONS[what]} (fmu_src/controller/controller_law.h)")
    T = controller.sample_time or 1.0 / controller.trim_inputs["frequency"]
    if not controller.delay < (MAX_PENDING - 1) * T:
        raise ControllerError(f"controller {controller.design}: delay {controller.delay} s is not below "
                              f"{MAX_PENDING - 1} sample times, the C law's maximum")
    if isinstance(controller, StateFeedback):
        Kx, Kw = controller.K[:, :ns], controller.K[:, ns:]
        A, B, C, D, G = controller.F_internal, controller.H_internal, -Kw, -Kx, controller.G_internal
        AW = np.zeros((nw, nu)) if controller.anti_windup is None else controller.anti_windup
        vlim = (np.full(nv, math.inf) if controller.virtual_limits is None
                else np.asarray(controller.virtual_limits, float))
    else:
        A, B, C, D = controller.Ac, controller.Bc, controller.Cc, controller.Dc
        G = np.zeros((nw, nv))
        AW = np.zeros((nw, nu)) if controller.anti_windup is None else controller.anti_windup
        vlim = np.full(nv, math.inf)
    return {"n_states": ns, "n_virtual": nv, "n_inputs": nu, "n_internal": nw,
            "sample_time": float(T), "delay": float(controller.delay),
            "sampling_phase": float(controller.sampling_phase),
            "states": list(controller.states), "inputs": list(controller.inputs),
            "reference": np.array([controller.trim_states[s] for s in controller.states], float),
            "trim": np.array([controller.trim_inputs[i] for i in controller.inputs], float),
            "input_low": np.array([controller.input_limits[i][0] for i in controller.inputs], float),
            "input_high": np.array([controller.input_limits[i][1] for i in controller.inputs], float),
            "virtual_limit": vlim, "mixer": np.asarray(controller.mixer, float),
            "A": np.asarray(A, float).reshape(nw, nw), "B": np.asarray(B, float).reshape(nw, ns),
            "C": np.asarray(C, float).reshape(nv, nw), "D": np.asarray(D, float).reshape(nv, ns),
            "G": np.asarray(G, float).reshape(nw, nv), "AW": np.asarray(AW, float).reshape(nw, nu)}


# ---------------------------------------------------------------------------------------------
# Controller.fmu: the law (fmu_src/controller/) behind the plant's generic FMI glue (fmu_src/),
# FMI 2.0 or 3.0 from the same sources, built by fmu_src/controller/CMakeLists.txt.

GLUE_SOURCES = ("fmi_instance.c",)
GLUE_HEADERS = ("fmi_instance.h", "fmi_states.h", "names.h")
CONTROLLER_SOURCES = ("model.c", "controller_law.c")
CONTROLLER_HEADERS = ("model.h", "controller_law.h")
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
# binaries/<platform> of the native (linux) and the cross-built Windows binary, per FMI version
PLATFORMS = {2: ("linux64", "win64"), 3: ("x86_64-linux", "x86_64-windows")}


def _c_number(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def _xml_number(x: float) -> str:
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(float(x))


def parameter_table(arrays: dict) -> list[tuple[str, str, float, str]]:
    """The FMU's parameters in the order model.c reads them: (C id, FMI name, value, description)."""
    ns, nu, nv, nw = arrays["n_states"], arrays["n_inputs"], arrays["n_virtual"], arrays["n_internal"]
    rows = [("sample_time", "sample_time", arrays["sample_time"], "controller period [s]"),
            ("delay", "delay", arrays["delay"], "from a sample to its command at the outputs [s]"),
            ("sampling_phase", "sampling_phase", arrays["sampling_phase"],
             "wingbeat phase of the samples (fraction after dorsal reversal): start the plant's wing_phase at "
             "2 pi sampling_phase; the controller samples at startTime + k sample_time"),
            ("trim_frequency", "trim_frequency", arrays["trim_frequency"], "the frequency output [Hz]")]

    def vector(key, names, what):
        for i, n in enumerate(names):
            rows.append((f"{key}_{i + 1}", f"{key}[{i + 1}]", float(arrays[key][i]), f"{what} {n}"))

    def matrix(key, shape, what):
        m = np.asarray(arrays[key], float).reshape(shape)
        for i in range(shape[0]):
            for j in range(shape[1]):
                rows.append((f"{key}_{i + 1}_{j + 1}", f"{key}[{i + 1},{j + 1}]", float(m[i, j]), what))

    vector("reference", arrays["states"], "reference (orbit at the sampling instant) of")
    vector("trim", arrays["inputs"], "trim of")
    vector("input_low", arrays["inputs"], "lower limit (-INF: none) of")
    vector("input_high", arrays["inputs"], "upper limit (INF: none) of")
    vector("virtual_limit", [f"v{i + 1}" for i in range(nv)], "|v| limit (INF: none) of")
    matrix("mixer", (nu, nv), "u - trim = mixer v")
    matrix("A", (nw, nw), "w_next = A w + B e + G v + AW (u - u_ask)")
    matrix("B", (nw, ns), "w_next = A w + B e + G v + AW (u - u_ask)")
    matrix("C", (nv, nw), "v = C w + D e")
    matrix("D", (nv, ns), "v = C w + D e")
    matrix("G", (nw, nv), "w_next = A w + B e + G v + AW (u - u_ask)")
    matrix("AW", (nw, nu), "w_next = A w + B e + G v + AW (u - u_ask)")
    return rows


def _variables_header(arrays: dict, params) -> str:
    lines = ["/* Generated by design/export.py from a controller file: do not edit. */",
             "#ifndef CONTROLLER_VARIABLES_H", "#define CONTROLLER_VARIABLES_H", "#include <math.h>",
             f"#define CTL_N_STATES {arrays['n_states']}", f"#define CTL_N_INPUTS {arrays['n_inputs']}",
             f"#define CTL_N_VIRTUAL {arrays['n_virtual']}", f"#define CTL_N_INTERNAL {arrays['n_internal']}",
             f"#define VR_FIRST_INPUT VR_{arrays['states'][0]}", f"#define VR_FIRST_COMMAND VR_{arrays['inputs'][0]}",
             "/* REAL(id, name, causality, variability, initial, start, description) */", "#define CTL_REALS(REAL) \\"]
    for s, y in zip(arrays["states"], arrays["reference"]):
        lines.append(f'REAL({s}, "{s}", input, continuous, none, {_c_number(y)}, "") \\')
    lines.append(f'REAL(frequency, "frequency", output, discrete, calculated, {_c_number(arrays["trim_frequency"])}, "") \\')
    for i, u in zip(arrays["inputs"], arrays["trim"]):
        lines.append(f'REAL({i}, "{i}", output, discrete, calculated, {_c_number(u)}, "") \\')
    for cid, name, value, _ in params:
        lines.append(f'REAL({cid}, "{name}", parameter, fixed, exact, {_c_number(value)}, "") \\')
    lines += ["", "#endif", ""]
    return "\n".join(lines)


DESCRIPTION = ("An InsectHover controller file's discrete law (docs/controller_file.md): samples its inputs every "
               "sample_time from the start time, releases each command delay later")
LOG_CATEGORIES = """  <LogCategories>
    <Category name="logStatusWarning"/>
    <Category name="logStatusDiscard"/>
    <Category name="logStatusError"/>
    <Category name="logStatusFatal"/>
    <Category name="logCalls"/>
  </LogCategories>"""
CAPABILITIES = {
    2: 'canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true" '
       'canBeInstantiatedOnlyOncePerProcess="false" providesDirectionalDerivative="false" '
       'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"',
    3: 'canGetAndSetFMUState="true" canSerializeFMUState="true" canBeInstantiatedOnlyOncePerProcess="false" '
       'providesDirectionalDerivatives="false" providesAdjointDerivatives="false" '
       'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" '
       'hasEventMode="false" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"'}


def _model_description(arrays: dict, params, guid: str, sources, fmi_version: int = 2) -> str:
    """modelDescription.xml of Controller.fmu, FMI 2.0 or 3.0 with the same variables (names,
    value references, causality, variability, start values): value references in the order of
    controller_variables.h (inputs, outputs, parameters), FMI 3's time after them (model.h)."""
    from xml.sax.saxutils import quoteattr
    v3 = fmi_version == 3
    rows = []    # (name, causality, variability, initial, start, description)
    for s, y in zip(arrays["states"], arrays["reference"]):
        rows.append((s, "input", "continuous", None, y, f"the plant output {s} (SI)"))
    for name in ["frequency", *arrays["inputs"]]:
        rows.append((name, "output", "discrete", "calculated", None, f"command to the plant input {name} (SI)"))
    for _, name, value, desc in params:
        rows.append((name, "parameter", "fixed", "exact", value, desc))
    variables = []
    if v3:
        variables.append(f'    <Float64 name="time" valueReference="{len(rows)}" causality="independent" '
                         f'variability="continuous" description="Simulation time [s]"/>')
    for vr, (name, causality, variability, initial, start, desc) in enumerate(rows):
        attrs = (f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
                 + (f' initial="{initial}"' if initial else "") + f" description={quoteattr(desc)}")
        if v3:
            variables.append(f"    <Float64 {attrs}" + (f' start="{_xml_number(start)}"' if start is not None else "")
                             + "/>")
        else:
            variables.append(f"    <ScalarVariable {attrs}>"
                             + (f'<Real start="{_xml_number(start)}"/>' if start is not None else "<Real/>")
                             + "</ScalarVariable>")
    outputs = [vr for vr, row in enumerate(rows) if row[1] == "output"]
    # with no delay a command depends on the inputs at its sample (direct feedthrough): FMI 2
    # names them by 1-based index, FMI 3 by value reference (the inputs come first: the same here)
    inputs = range(arrays["n_states"])
    if arrays["delay"] == 0:
        deps = " ".join(str(vr if v3 else vr + 1) for vr in inputs)
    else:
        deps = ""
    if v3:
        structure = "\n".join([*(f'    <Output valueReference="{vr}" dependencies="{deps}"/>' for vr in outputs),
                               *(f'    <InitialUnknown valueReference="{vr}" dependencies="{deps}"/>' for vr in outputs)])
        interface = f'  <CoSimulation modelIdentifier="Controller" {CAPABILITIES[3]}/>'
        root = (f'<fmiModelDescription fmiVersion="3.0" modelName="Controller" instantiationToken="{guid}"\n'
                f'  description="{DESCRIPTION}"\n'
                f'  version="0.1.0" generationTool="InsectHover design/export.py" variableNamingConvention="structured">')
    else:
        unknowns = "\n".join(f'      <Unknown index="{vr + 1}" dependencies="{deps}"/>' for vr in outputs)
        structure = f"    <Outputs>\n{unknowns}\n    </Outputs>\n    <InitialUnknowns>\n{unknowns}\n    </InitialUnknowns>"
        files = "\n".join(f'      <File name="{f}"/>' for f in sources)
        interface = (f'  <CoSimulation modelIdentifier="Controller" {CAPABILITIES[2]}>\n'
                     f'    <SourceFiles>\n{files}\n    </SourceFiles>\n  </CoSimulation>')
        root = (f'<fmiModelDescription fmiVersion="2.0" modelName="Controller" guid="{guid}"\n'
                f'  description="{DESCRIPTION}"\n'
                f'  version="0.1.0" generationTool="InsectHover design/export.py" variableNamingConvention="structured" '
                f'numberOfEventIndicators="0">')
    return "\n".join(['<?xml version="1.0" encoding="UTF-8"?>', root, interface, LOG_CATEGORIES,
                      f'  <DefaultExperiment startTime="0" stepSize="{_xml_number(arrays["sample_time"])}"/>',
                      "  <ModelVariables>", *variables, "  </ModelVariables>",
                      "  <ModelStructure>", structure, "  </ModelStructure>", "</fmiModelDescription>", ""])


def _build_description(sources) -> str:
    """FMI 3.0's sources/buildDescription.xml: the C files an importer compiles."""
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in sources)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            '  <BuildConfiguration modelIdentifier="Controller">\n    <SourceFileSet language="C99">\n'
            f'{files}\n    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n')


def _apply_settings(arrays: dict, params: list, settings: dict | None) -> None:
    """--set NAME=VALUE over the file's numbers, in place; ControllerError names a bad one."""
    names = {p[1]: k for k, p in enumerate(params)}
    for name, value in (settings or {}).items():
        if name not in names:
            raise ControllerError(f"--set {name}: not a parameter of Controller.fmu "
                                  f"({', '.join(list(names)[:6])}, ...)")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ControllerError(f"--set {name}={value!r}: not a number") from None
        if math.isnan(value):
            raise ControllerError(f"--set {name}: NaN is not admissible")
        cid, n, _, desc = params[names[name]]
        params[names[name]] = (cid, n, value, desc)
        if name in ("delay", "sample_time", "sampling_phase"):
            arrays[name] = value


def export_controller(path, out_dir=".", settings: dict | None = None, sanitize: bool = False,
                      fmi_version: int = 2, win64: bool = False, progress=None) -> Path:
    """Controller.fmu (Co-Simulation; FMI 2.0, or FMI 3.0 with fmi_version=3) of the controller
    file at path, in out_dir; settings {parameter name: value} override the file's numbers
    (names as in its modelDescription.xml: delay, sample_time, A[1,2], ...).  The binary is
    built by fmu_src/controller/CMakeLists.txt, which the FMU's sources/ carry; win64 adds the
    Windows binary cross-built with mingw-w64 (x86_64-w64-mingw32-gcc); sanitize builds the
    native binary with ASan+UBSan.  Returns the FMU's path.  Needs CMake and a C compiler;
    pyfmu.build.BuildError when a build fails or mingw-w64 is absent."""
    import hashlib
    import os
    import shutil
    import tempfile

    from pyfmu.build import MINGW, BuildError, _run, cmake_executable
    from pyfmu.paths import project_root

    from .controller import load_controller

    if fmi_version not in (2, 3):
        raise ControllerError(f"fmi_version = {fmi_version!r}: use 2 or 3")
    say = progress or (lambda msg: None)
    ctrl = load_controller(path)
    arrays = law_arrays(ctrl)
    arrays["trim_frequency"] = float(ctrl.trim_inputs["frequency"])
    params = parameter_table(arrays)
    _apply_settings(arrays, params, settings)
    cmake = cmake_executable()
    mingw = shutil.which(MINGW) if win64 else None
    if win64 and mingw is None:
        raise BuildError(f"--win64: {MINGW} not found: install mingw-w64 (apt-get install gcc-mingw-w64-x86-64)")
    src = project_root() / "fmu_src"
    fmi = f"fmi{fmi_version}"
    glue = (*GLUE_SOURCES, f"{fmi}Functions.c", *GLUE_HEADERS)
    own = (*CONTROLLER_SOURCES, *CONTROLLER_HEADERS, "CMakeLists.txt")
    header = _variables_header(arrays, params)
    guid_hash = hashlib.md5(f"fmi={fmi_version}\n".encode() + header.encode()
                            + b"".join((src / f).read_bytes() for f in glue)
                            + b"".join((src / "controller" / f).read_bytes() for f in own)).hexdigest()
    guid = "{%s-%s-%s-%s-%s}" % (guid_hash[:8], guid_hash[8:12], guid_hash[12:16], guid_hash[16:20], guid_hash[20:32])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="insecthover-controller-") as tmp:
        stage = Path(tmp) / "fmu"
        sources = stage / "sources"
        (sources / fmi).mkdir(parents=True)
        # one flat directory: the glue's #include "model.h" finds the controller's model.h
        for f in glue:
            shutil.copy(src / f, sources / f)
        for f in own:
            shutil.copy(src / "controller" / f, sources / f)
        for f in FMI_HEADERS[fmi_version]:
            shutil.copy(src / fmi / f, sources / fmi / f)
        (sources / "controller_variables.h").write_text(header)
        (sources / "guid.h").write_text(f'#define INSECT_GUID "{guid}"\n')
        c_files = [*GLUE_SOURCES, f"{fmi}Functions.c", *CONTROLLER_SOURCES]
        if fmi_version == 3:
            (sources / "buildDescription.xml").write_text(_build_description(c_files))
        (stage / "modelDescription.xml").write_text(_model_description(arrays, params, guid, c_files, fmi_version))
        if win64:
            say(f"cross-building the Windows binary with {mingw}")
            cross = Path(tmp) / "build-win64"
            _run([cmake, "-S", str(sources), "-B", str(cross), "-DCMAKE_BUILD_TYPE=Release",
                  "-DCMAKE_SYSTEM_NAME=Windows", f"-DCMAKE_C_COMPILER={mingw}"])
            _run([cmake, "--build", str(cross), "--target", "Controller"])
            target = stage / "binaries" / PLATFORMS[fmi_version][1]
            target.mkdir(parents=True)
            shutil.copy(cross / "Controller.dll", target / "Controller.dll")
        say("compiling Controller.fmu")
        native = Path(tmp) / "build"
        _run([cmake, "-S", str(sources), "-B", str(native), "-DCMAKE_BUILD_TYPE=Release",
              f"-DCONTROLLER_SANITIZE={'ON' if sanitize else 'OFF'}"])
        _run([cmake, "--build", str(native)])
        fmu = out_dir / "Controller.fmu"
        staged = out_dir / f".Controller.fmu.{os.getpid()}"   # into place atomically
        shutil.copyfile(native / "Controller.fmu", staged)
        os.replace(staged, fmu)
    say(f"wrote {fmu}")
    return fmu
