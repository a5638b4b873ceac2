"""The closed loop as a standard system, and the masters that fly it.

``export_closed_loop`` writes, beside ``Controller.fmu`` (``design.export``):

- ``ClosedLoop.ssp``: the plant FMU (component ``plant``) and Controller.fmu (``controller``),
  every Controller.fmu input connected to the plant output of the same name and every
  Controller.fmu output to the plant input of the same name, in one flat system; the plant's
  parameter set ``resources/ClosedLoop.ssv`` (bound to the plant) holds all its parameters at
  their start values, the start state on the controller's reference at its sampling phase
  (``x_start`` ... ``r_start``, ``wing_phase_start``), the trim of any command input the
  controller does not drive, and the ``--set`` values of plant variables.
- ``ClosedLoop.fmu``: the two FMUs in one FMU Manipulation Toolbox container (``fmucontainer``,
  FMI 2.0 Co-Simulation), the same links, the parameter set as start values, the twelve body
  states as its outputs, the plant's parameters exposed (``insecthover.<name>``).

``fly`` runs a scenario through one master ("fmpy": ``design.verify``'s own loop; "ssp":
``fmpy.ssp.simulate_ssp`` on ClosedLoop.ssp; "container": ClosedLoop.fmu in FMPy, in a process of
its own; "libcosim": libcosim's SSP loader through libcosimpy) and gives back a
``design.verify.Run`` judged as verify judges its own.  Each tool's limits and the workaround
taken here are in docs/closed_loop.md.
"""
from __future__ import annotations

import contextlib
import json
import math
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from pyfmu.simulate import BODY_STATES, model_description, operating_point, unzipped

PLANT, CONTROLLER = "plant", "controller"
MASTERS = ("fmpy", "ssp", "container", "libcosim")
SSV_RESOURCE = "resources/ClosedLoop.ssv"
COMMAND = "command"                 # ClosedLoop.fmu's outputs command.<name>: Controller.fmu's outputs
CONTAINER_PLANT = "insecthover"     # fmucontainer names an embedded FMU after its file (InsectHover.fmu)
NS_PER_S = 1_000_000_000


class ClosedLoopError(ValueError):
    """A closed-loop file or setting is refused; the message names the file, variable or tool."""


# ---------------------------------------------------------------------------------------------
# The plant's side: its variables, the parameter set, settings checked before any tool sees them

def _typed(var, value):
    """value (a start string, a number or a bool) as the Python type of an FMI 2 variable."""
    if var.type == "Boolean":
        if isinstance(value, str):
            if value.strip().lower() not in ("true", "false", "1", "0"):
                raise ClosedLoopError(f"{var.name}={value!r}: a Boolean is true or false")
            return value.strip().lower() in ("true", "1")
        return bool(value)
    if var.type == "Integer":
        return int(value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ClosedLoopError(f"{var.name}={value!r}: not a number") from None
    if math.isnan(x):
        raise ClosedLoopError(f"{var.name}: NaN is not admissible")
    return x


def plant_variables(plant_fmu) -> dict:
    """{name: FMPy ScalarVariable} of the plant FMU."""
    return {v.name: v for v in model_description(plant_fmu).modelVariables}


def connections(plant_fmu, controller_fmu) -> list[tuple[str, str, str, str]]:
    """(start element, connector, end element, connector): every Controller.fmu input from the
    plant output of the same name, every Controller.fmu output to the plant input of the same
    name; a name the plant lacks raises ClosedLoopError."""
    pv = plant_variables(plant_fmu)
    out = []
    for v in model_description(controller_fmu).modelVariables:
        if v.causality not in ("input", "output"):
            continue
        want = "output" if v.causality == "input" else "input"
        if v.name not in pv or pv[v.name].causality != want:
            raise ClosedLoopError(f"Controller.fmu {v.causality} {v.name}: the plant has no {want} of that name")
        out.append((PLANT, v.name, CONTROLLER, v.name) if v.causality == "input" else (CONTROLLER, v.name, PLANT, v.name))
    return out


def plant_parameter_set(plant_fmu, controller, perturbation: dict | None = None, settings: dict | None = None,
                        driven: set | None = None) -> dict:
    """{plant variable: value} of the closed loop: every parameter at its start value, the start
    state on the controller's reference (plus perturbation {body state: SI}) at its sampling
    phase, every command input at the controller's trim, then settings {plant parameter or
    input: value; an input in driven (those Controller.fmu drives) is refused}."""
    from .verify import controller_reference
    pv = plant_variables(plant_fmu)
    values = {n: _typed(v, v.start) for n, v in pv.items()
              if v.causality == "parameter" and v.start is not None}
    ref = controller_reference(controller)
    start = {**ref, **{k: ref[k] + float(dv) for k, dv in (perturbation or {}).items()}}
    start["wing_phase"] = 2 * math.pi * controller.sampling_phase
    values.update(operating_point(start))
    # every command input starts at the trim, driven or not: the plant's command filter is
    # initialized from its inputs, and Controller.fmu's outputs are the trim until its first release
    for name, u in controller.trim_inputs.items():
        values[name] = float(u)
    for name, value in (settings or {}).items():
        var = pv.get(name)
        if var is None or var.causality not in ("parameter", "input"):
            raise ClosedLoopError(f"--set {name}: not a parameter or input of the plant FMU")
        if var.causality == "input" and name in (driven or set()):
            raise ClosedLoopError(f"--set {name}: the plant input is driven by Controller.fmu")
        values[name] = _typed(var, value)
    return values


def split_settings(settings: dict, controller_names, plant_fmu) -> tuple[dict, dict]:
    """--set values into (Controller.fmu's, the plant's): a name of one of them goes there; a
    prefix "controller." or "plant." chooses; an unknown or ambiguous name raises ClosedLoopError."""
    pv = plant_variables(plant_fmu)
    plant_names = {n for n, v in pv.items() if v.causality in ("parameter", "input")}
    ctl, plant = {}, {}
    for name, value in (settings or {}).items():
        if name.startswith(CONTROLLER + "."):
            ctl[name[len(CONTROLLER) + 1:]] = value
        elif name.startswith(PLANT + "."):
            plant[name[len(PLANT) + 1:]] = value
        elif name in controller_names and name in plant_names:
            raise ClosedLoopError(f"--set {name}: both Controller.fmu and the plant have it; "
                                  f"write controller.{name} or plant.{name}")
        elif name in controller_names:
            ctl[name] = value
        elif name in plant_names:
            plant[name] = value
        else:
            raise ClosedLoopError(f"--set {name}: neither a parameter of Controller.fmu nor a parameter or input "
                                  "of the plant FMU")
    return ctl, plant


def check_initializes(fmu, values: dict, model_identifier: str) -> None:
    """Instantiate the FMU in FMPy, set values {name: value} and initialize: what a master that
    aborts on fmi2Error (libcosim) would meet, met here first.  ClosedLoopError names the FMU,
    the variable and what it logged."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    from pyfmu.simulate import set_value
    md = model_description(fmu)
    log = []

    def logger(env, instance, status, category, message):
        if status >= 2:                                  # errors (fmi2Discard and worse)
            log.append(message.decode("utf-8", "replace"))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu), modelIdentifier=model_identifier,
                      instanceName="check")
    slave.instantiate(callbacks=callbacks)
    name = "initialization"
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in values.items():
            set_value(slave, md, name, value)
        name = "initialization"
        slave.exitInitializationMode()
        slave.terminate()
    except Exception as exc:
        raise ClosedLoopError(f"{Path(fmu).name}: {name} refused: {'; '.join(log) or exc}") from None
    finally:
        slave.freeInstance()


# ---------------------------------------------------------------------------------------------
# Writing ClosedLoop.ssp and ClosedLoop.fmu

def _ssv_value(value) -> str:
    if isinstance(value, bool):
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    if isinstance(value, int):
        return f'<ssv:Integer value="{value}"/>'
    return f'<ssv:Real value="{float(value)!r}"/>'


def parameter_set_xml(values: dict, name: str = "plant") -> str:
    """An SSP 1.0 parameter set (.ssv) of {name: value} (Real, Integer, Boolean by Python type)."""
    rows = "\n".join(f'    <ssv:Parameter name={quoteattr(n)}>{_ssv_value(v)}</ssv:Parameter>' for n, v in values.items())
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name={quoteattr(name)}>
  <ssv:Parameters>
{rows}
  </ssv:Parameters>
</ssv:ParameterSet>
'''


def _ssd(plant_fmu, controller_fmu, links, stop_time: float) -> str:
    pv = plant_variables(plant_fmu)

    def connector(name, kind):
        return f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>'

    plant_in = [c for (s, c, e, _) in links if e == PLANT]
    plant_out = list(dict.fromkeys([*(c for (s, c, e, _) in links if s == PLANT), *BODY_STATES]))
    ctl = [(c, "input") for (s, c, e, _) in links if e == CONTROLLER] + \
          [(c, "output") for (s, c, e, _) in links if s == CONTROLLER]
    # no connector for an unconnected plant input (the disturbances): FMPy's SSP fails on one
    plant_conn = [connector(n, "input") for n in plant_in] + [connector(n, "output") for n in plant_out if n in pv]
    ctl_conn = [connector(n, k) for n, k in ctl]
    conns = "\n".join(f'      <ssd:Connection startElement="{s}" startConnector="{a}" endElement="{e}" endConnector="{b}"/>'
                      for s, a, e, b in links)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="ClosedLoop"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="ClosedLoop" description="an InsectHover controller file's Controller.fmu flying the plant FMU; communication step: one that divides sample_time and delay (design.closedloop)">
    <ssd:Elements>
      <ssd:Component name="{PLANT}" source="resources/{Path(plant_fmu).name}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(plant_conn)}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="{SSV_RESOURCE}"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="{CONTROLLER}" source="resources/{Path(controller_fmu).name}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(ctl_conn)}
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{conns}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}"/>
</ssd:SystemStructureDescription>
'''


def write_ssp(path, plant_fmu, controller_fmu, values: dict, stop_time: float) -> Path:
    """ClosedLoop.ssp at path: SystemStructure.ssd, the two FMUs and the plant's parameter set
    values in resources/."""
    path = Path(path)
    links = connections(plant_fmu, controller_fmu)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", _ssd(plant_fmu, controller_fmu, links, stop_time))
        z.writestr(SSV_RESOURCE, parameter_set_xml(values))
        z.write(plant_fmu, f"resources/{Path(plant_fmu).name}")
        z.write(controller_fmu, f"resources/{Path(controller_fmu).name}")
    return path


def _start_string(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, int) else repr(float(value))


def container_description(plant_fmu, controller_fmu, values: dict, step: float) -> dict:
    """fmucontainer's JSON of ClosedLoop.fmu: explicit links by name, the body states as outputs,
    the parameter set as start values, the plant's parameters and unconnected inputs exposed."""
    plant, ctl = Path(plant_fmu).name, Path(controller_fmu).name
    files = {PLANT: plant, CONTROLLER: ctl}
    return {"name": "ClosedLoop.fmu", "fmu": [ctl, plant], "step_size": step,
            "auto_link": False, "auto_input": True, "auto_output": False, "auto_parameter": True,
            "link": [[files[s], a, files[e], b] for s, a, e, b in connections(plant_fmu, controller_fmu)],
            "output": [[plant, s, s] for s in BODY_STATES]
            # the commands too (the names controller.* are the container's own locals)
            + [[ctl, b, f"{COMMAND}.{b}"] for s, a, e, b in connections(plant_fmu, controller_fmu) if s == CONTROLLER],
            "start": [[plant, n, _start_string(v)] for n, v in values.items()]}


def write_container(path, plant_fmu, controller_fmu, values: dict, step: float) -> Path:
    """ClosedLoop.fmu at path, made by fmucontainer (FMI 2.0) from container_description; its
    run's output in the RuntimeError when it makes none."""
    if shutil.which("fmucontainer") is None:
        raise ClosedLoopError("fmucontainer not found (pip install fmu-manipulation-toolbox)")
    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        shutil.copyfile(plant_fmu, tmp / Path(plant_fmu).name)
        shutil.copyfile(controller_fmu, tmp / Path(controller_fmu).name)
        (tmp / "closed_loop.json").write_text(json.dumps(container_description(plant_fmu, controller_fmu, values, step),
                                                         indent=1))
        done = subprocess.run(["fmucontainer", "-container", "closed_loop.json"], cwd=tmp, capture_output=True,
                              text=True, timeout=600)
        made = tmp / "ClosedLoop.fmu"
        if not made.is_file():
            raise RuntimeError(f"fmucontainer made no ClosedLoop.fmu:\n{done.stdout[-3000:]}{done.stderr[-3000:]}")
        shutil.move(str(made), path)
    return path


@dataclass
class ClosedLoopFiles:
    controller_fmu: Path
    ssp: Path
    container: Path | None
    plant_fmu: Path
    parameters: dict            # the plant's parameter set (ClosedLoop.ssv)
    step: float                 # [s] the communication step: sample_time / design.verify.SUBSTEPS


def export_closed_loop(controller_path, out_dir=".", settings: dict | None = None, plant_fmu=None,
                       container: bool = True, wingbeats: int = 120, win64: bool = False,
                       progress=None) -> ClosedLoopFiles:
    """Controller.fmu, ClosedLoop.ssp and (container=True) ClosedLoop.fmu of a controller file in
    out_dir.  settings {name: value}: Controller.fmu's parameters (``design.export``) and the
    plant's parameters and free inputs (e.g. theta_start=0.698, dist_torque_y=1e-9), split by
    ``split_settings``; each FMU is initialized with its values in FMPy first, so a refused value
    is named here and not by a master that aborts.  plant_fmu: default the controller's species
    built (``pyfmu.build_fmu``; with its win64 binary too when win64).  wingbeats: the SSP's
    DefaultExperiment stop time in sample times.  win64: Controller.fmu (and the default plant)
    also with the Windows binary (mingw-w64).  progress(message): called at each stage."""
    from pyfmu import build_fmu

    from .controller import load_controller
    from .export import export_controller, law_arrays, parameter_table
    from .verify import SUBSTEPS

    ctrl = load_controller(controller_path)
    plant_fmu = Path(plant_fmu or build_fmu(ctrl.species or "drosophila", win64=win64, progress=progress))
    arrays = law_arrays(ctrl)
    arrays["trim_frequency"] = float(ctrl.trim_inputs["frequency"])
    ctl_names = {p[1] for p in parameter_table(arrays)}
    ctl_settings, plant_settings = split_settings(settings or {}, ctl_names, plant_fmu)
    # Controller.fmu's outputs: frequency and the file's inputs (checked against the FMU below)
    driven = {"frequency", *ctrl.inputs}
    values = plant_parameter_set(plant_fmu, ctrl, settings=plant_settings, driven=driven)
    check_initializes(plant_fmu, values, "InsectHover")
    out_dir = Path(out_dir)
    controller_fmu = export_controller(controller_path, out_dir, ctl_settings, win64=win64, progress=progress)
    made = {b for (s, a, e, b) in connections(plant_fmu, controller_fmu) if e == PLANT}
    if made != driven:
        raise RuntimeError(f"Controller.fmu drives {sorted(made)}, not frequency and the file's inputs")
    check_initializes(controller_fmu, {}, "Controller")
    T = _parameter(controller_fmu, "sample_time")
    step = T / SUBSTEPS
    ssp = write_ssp(out_dir / "ClosedLoop.ssp", plant_fmu, controller_fmu, values, wingbeats * T)
    fmu = write_container(out_dir / "ClosedLoop.fmu", plant_fmu, controller_fmu, values, step) if container else None
    return ClosedLoopFiles(controller_fmu, ssp, fmu, plant_fmu, values, step)


def _parameter(fmu, name: str) -> float:
    return float(next(v.start for v in model_description(fmu).modelVariables if v.name == name))


# ---------------------------------------------------------------------------------------------
# Masters.  Each returns (times [s], {body state: values}, {command: values}) at every
# communication point n * step, n = 0 ... wingbeats * SUBSTEPS, and applies values {plant
# variable: value} over the parameter set (a perturbed start, a constant disturbance, the
# unsteady terms); signals {plant input: d(t)} are time-varying disturbances, set at each step.

def read_parameter_set(ssp) -> dict:
    """The plant's parameter set of ClosedLoop.ssp, read by fmpy.ssp's read_ssv, with the two
    corrections its simulate_ssp needs: Booleans as bool (it sets a Boolean to value != 0.0, so
    the string "false" would be true) and values as numbers."""
    from fmpy.ssp.ssd import read_ssv
    pset = read_ssv(str(ssp), resource=SSV_RESOURCE)
    out = {}
    for p in pset.parameters:
        if p.type == "Boolean":
            out[p.name] = p.value.strip().lower() in ("true", "1")
        elif p.type == "Integer":
            out[p.name] = int(p.value)
        else:
            out[p.name] = float(p.value)
    return out


@contextlib.contextmanager
def _fmpy_ssp_starts_from_initial_outputs(record: dict):
    """fmpy.ssp.simulate_ssp starts every connection at 0.0 and applies them only after the
    first step: the plant would get frequency 0 (which it refuses) and Controller.fmu its first
    sample of zeros.  This wraps its instantiate_fmu so that, after each component is
    initialized, its output connectors hold its outputs and every connection from them is
    applied (FMI 2 allows reading outputs once initialized); the initial body states go to
    record.  FMPy's own loop then runs unchanged."""
    import fmpy.ssp.simulation as sim
    from fmpy.ssp.ssd import get_connections
    original = sim.instantiate_fmu

    def instantiate(component, *args, **kwargs):
        original(component, *args, **kwargs)
        for c in component.connectors:
            if c.kind == "output":
                c.value = sim.get_value(component, c.name)
                record[f"{component.name}.{c.name}"] = c.value
        for a, b in get_connections(component.parent):
            if a.kind == "output" and getattr(a, "value", None) is not None and a in component.connectors:
                b.value = a.value

    sim.instantiate_fmu = instantiate
    try:
        yield
    finally:
        sim.instantiate_fmu = original


def _controller_outputs(series: dict, prefix: str) -> dict:
    """{command: values} of the Controller.fmu outputs among series {prefix + name: values}."""
    return {n[len(prefix):]: v for n, v in series.items() if n.startswith(prefix) and n[len(prefix):] not in BODY_STATES}


def run_fmpy_ssp(ssp, values: dict, n_steps: int, step: float, signals: dict | None = None):
    """ClosedLoop.ssp in fmpy.ssp.simulate_ssp, the parameter set passed as parameter_set (it does
    not apply the SSD's ParameterBindings), names prefixed by the component ("plant.mass"; it
    ignores unprefixed ones).  Time-varying disturbances cannot be applied (an unconnected plant
    input is no connector of the SSD, see _ssd): ClosedLoopError."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet
    if signals:
        raise ClosedLoopError(f"master ssp (fmpy.ssp): a time-varying disturbance ({', '.join(signals)}) cannot be "
                              "applied; constant ones are parameter-set start values")
    params = {**read_parameter_set(ssp), **values}
    pset = ParameterSet(name="plant")
    for name, value in params.items():
        p = Parameter(name=f"{PLANT}.{name}")
        p.value = value
        pset.parameters.append(p)
    initial = {}
    with _fmpy_ssp_starts_from_initial_outputs(initial):
        # its loop runs while time < stop_time, time accumulated: half a step short gives n_steps
        rows = simulate_ssp(str(ssp), start_time=0.0, stop_time=(n_steps - 0.5) * step, step_size=step,
                            parameter_set=pset)
    if len(rows) != n_steps:
        raise RuntimeError(f"fmpy.ssp ran {len(rows)} steps, not {n_steps}")
    # each row carries its step's start time with the values at its end
    times = step * np.arange(n_steps + 1)
    series = {n: np.concatenate([[initial[n]], rows[n]]) for n in initial}
    states = {s: series[f"{PLANT}.{s}"] for s in BODY_STATES}
    return times, states, _controller_outputs(series, CONTROLLER + ".")


CONTAINER_SCRIPT = r'''
import json, sys
import numpy as np
from fmpy import simulate_fmu
job = json.loads(sys.stdin.read())
inputs = None
if job["signals"]:
    names = list(job["signals"])
    inputs = np.array([tuple([t] + [job["signals"][n][i] for n in names]) for i, t in enumerate(job["times"])],
                      dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
r = simulate_fmu(job["fmu"], fmi_type="CoSimulation", start_time=0.0, stop_time=job["stop"],
                 output_interval=job["step"], start_values=job["start"], input=inputs, output=job["output"],
                 validate=False)
print(json.dumps({n: r[n].tolist() for n in r.dtype.names}))
'''


def container_name(md, plant_name: str) -> str:
    """The ClosedLoop.fmu variable of a plant parameter (insecthover.<name>) or unconnected plant
    input (<name>, an input of the container)."""
    names = {v.name: v.causality for v in md.modelVariables}
    if names.get(f"{CONTAINER_PLANT}.{plant_name}") == "parameter":
        return f"{CONTAINER_PLANT}.{plant_name}"
    if names.get(plant_name) == "input":
        return plant_name
    raise ClosedLoopError(f"ClosedLoop.fmu has no parameter {CONTAINER_PLANT}.{plant_name} and no input {plant_name} "
                          "(fmucontainer exposes the plant's parameters and its unconnected inputs)")


def run_container(fmu, values: dict, n_steps: int, step: float, signals: dict | None = None, every: int = 1):
    """ClosedLoop.fmu in FMPy's simulate_fmu (communication step = step), in a Python process of
    its own (the container's loader has crashed in a process that had loaded other FMUs);
    values as start values of the exposed plant parameters and inputs (``container_name``),
    signals as FMPy input tables at the communication points.  every: the master's communication
    step in container steps (the container steps internally at its own step between them)."""
    md = model_description(fmu)
    start = {container_name(md, name): value for name, value in values.items()}
    times = step * np.arange(n_steps + 1)
    sig = {container_name(md, name): [float(fn(t)) for t in times] for name, fn in (signals or {}).items()}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    if n_steps % every or (sig and every != 1):
        raise ClosedLoopError(f"run_container: {n_steps} steps are not a whole number of {every}-step communication "
                              "steps, or signals at a communication step longer than the container's")
    job = {"fmu": str(fmu), "stop": n_steps * step, "step": every * step, "start": start, "signals": sig,
           "times": times.tolist(), "output": outputs}
    done = subprocess.run([sys.executable, "-c", CONTAINER_SCRIPT], input=json.dumps(job), capture_output=True,
                          text=True, timeout=3600)
    if done.returncode:
        raise RuntimeError(f"ClosedLoop.fmu in FMPy failed (exit {done.returncode}):\n{done.stderr[-3000:]}")
    r = json.loads(done.stdout.strip().splitlines()[-1])
    t = np.array(r["time"])
    if len(t) != n_steps // every + 1:
        raise RuntimeError(f"ClosedLoop.fmu: {len(t)} result rows, not {n_steps // every + 1}")
    return t, {s: np.array(r[s]) for s in BODY_STATES}, _controller_outputs({n: np.array(r[n]) for n in r},
                                                                             COMMAND + ".")


def libcosim_step_ns(step: float) -> int:
    """libcosim's time is a whole number of nanoseconds: the step rounded to one."""
    return max(1, round(step * NS_PER_S))


def run_libcosim(ssp, values: dict, n_steps: int, step: float, signals: dict | None = None,
                 controller_values: dict | None = None):
    """ClosedLoop.ssp in libcosim (libcosimpy's CosimExecution.from_ssp_file, fixed step), values
    as initial values over the SSP's parameter set, signals through an override manipulator at
    each step.  libcosim's clock counts whole nanoseconds, so the step is rounded to one
    (``libcosim_step_ns``) and controller_values (Controller.fmu's sample_time and delay as
    whole multiples of it, chosen by ``fly``) keep the controller's samples on communication
    points.  Every value is first checked in FMPy (``check_initializes``): libcosim aborts the
    process when an FMU returns fmi2Error."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(ssp) as z:
            z.extractall(tmp)
        plant_fmu = Path(tmp) / "resources" / "InsectHover.fmu"
        ctl_fmu = Path(tmp) / "resources" / "Controller.fmu"
        check_initializes(plant_fmu, {**read_parameter_set(ssp), **values}, "InsectHover")
        check_initializes(ctl_fmu, controller_values or {}, "Controller")
        ns = libcosim_step_ns(step)
        execution = CosimExecution.from_ssp_file(ssp_path=tmp, step_size=ns)
        p = execution.slave_index_from_instance_name(PLANT)
        c = execution.slave_index_from_instance_name(CONTROLLER)
        pvars = {v.name.decode(): v for v in execution.slave_variables(p)}
        cvars = {v.name.decode(): v for v in execution.slave_variables(c)}
        pmd = plant_variables(plant_fmu)
        for index, table, vals in ((p, pvars, values), (c, cvars, controller_values or {})):
            for name, value in vals.items():
                ref = table[name].reference
                kind = pmd[name].type if table is pvars else "Real"
                if kind == "Boolean":
                    execution.boolean_initial_value(index, ref, bool(value))
                elif kind == "Integer":
                    execution.integer_initial_value(index, ref, int(value))
                else:
                    execution.real_initial_value(index, ref, float(value))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        manipulator = CosimManipulator.create_override() if signals else None
        if manipulator is not None:
            execution.add_manipulator(manipulator)
        refs = [pvars[s].reference for s in BODY_STATES]
        commands = [v.name for v in model_description(ctl_fmu).modelVariables if v.causality == "output"]
        crefs = [cvars[n].reference for n in commands]
        crows = []
        sig_refs = [pvars[n].reference for n in (signals or {})]
        rows, times = [], []
        for n in range(n_steps + 1):
            t = n * ns / NS_PER_S
            if n:
                rows.append(observer.last_real_values(p, refs))
                crows.append(observer.last_real_values(c, crefs))
                times.append(t)
            if n == n_steps:
                break
            if manipulator is not None:
                manipulator.slave_real_values(p, sig_refs, [float(fn(t)) for fn in signals.values()])
            if not execution.step(1):
                raise RuntimeError(f"libcosim: step {n} failed")
    # before the first step libcosim has not initialized: the start state is the parameter set's,
    # the commands the trim (Controller.fmu's outputs until its first release)
    params = {**read_parameter_set(ssp), **values}
    xs = np.array([[params[f"{s}_start"] for s in BODY_STATES], *rows])
    us = np.array([[params[n] for n in commands], *crows])
    return (np.array([0.0, *times]), {s: xs[:, i] for i, s in enumerate(BODY_STATES)},
            {n: us[:, j] for j, n in enumerate(commands)})


# ---------------------------------------------------------------------------------------------
# A verify scenario through any master

def _constant(fn, times) -> float | None:
    """fn's value when it is the same at every communication point, else None."""
    values = {float(fn(t)) for t in times}
    return values.pop() if len(values) == 1 else None


def libcosim_controller_values(controller_fmu, step: float) -> dict:
    """Controller.fmu's sample_time and delay on libcosim's nanosecond clock: the sample time
    SUBSTEPS whole steps of ``libcosim_step_ns``, a delay that is a whole number of steps kept
    so, any other rounded to the nanosecond (the controller compares its instants with the
    communication points to 1e-9 sample times, and libcosim's points are whole nanoseconds)."""
    from .verify import SUBSTEPS
    ns = libcosim_step_ns(step)
    delay = _parameter(controller_fmu, "delay")
    steps = delay / step
    delay_ns = round(steps) * ns if abs(steps - round(steps)) < 1e-9 else round(delay * NS_PER_S)
    return {"sample_time": SUBSTEPS * ns / NS_PER_S, "delay": delay_ns / NS_PER_S}


def fly(master: str, controller, files: ClosedLoopFiles | None, reference: dict, perturbation: dict,
        wingbeats: int, name: str = "", disturbance: dict | None = None, parameters: dict | None = None):
    """One verify scenario through master (MASTERS), as ``design.verify.Run``: "fmpy" is
    ``simulate_closed_loop`` itself; the others fly ``files`` (``export_closed_loop``) from the
    start state reference + perturbation, with the plant's parameters (e.g. the unsteady terms)
    and disturbance {plant input: d(t)}: constant ones as the inputs' start values, time-varying
    ones set at every communication step (not in "ssp": ClosedLoopError).  The body states
    sampled every sample time, the commands at the end of each period."""
    from .verify import SUBSTEPS, make_run, simulate_closed_loop
    if master not in MASTERS:
        raise ClosedLoopError(f"--master {master}: one of {', '.join(MASTERS)}")
    if master == "fmpy":
        return simulate_closed_loop(controller, files.plant_fmu if files else None, reference, perturbation,
                                    wingbeats=wingbeats, name=name, disturbance=disturbance, parameters=parameters)
    n_steps = wingbeats * SUBSTEPS
    times = files.step * np.arange(n_steps + 1)
    values = operating_point({k: reference[k] + float(v) for k, v in perturbation.items()})
    values.update(parameters or {})
    signals = {}
    for d, fn in (disturbance or {}).items():
        c = _constant(fn, times)
        if c is None:
            signals[d] = fn
        else:
            values[d] = c
    if master == "ssp":
        t, states, commands = run_fmpy_ssp(files.ssp, values, n_steps, files.step, signals)
    elif master == "container":
        if files.container is None:
            raise ClosedLoopError("master container: no ClosedLoop.fmu was made")
        t, states, commands = run_container(files.container, values, n_steps, files.step, signals)
    else:
        t, states, commands = run_libcosim(files.ssp, values, n_steps, files.step, signals,
                                           libcosim_controller_values(files.controller_fmu, files.step))
    k = np.arange(0, n_steps + 1, SUBSTEPS)
    dev = {s: states[s][k] - reference[s] for s in BODY_STATES}
    us = np.array([commands[i][k[1:]] for i in controller.inputs]).T.reshape(len(k) - 1, len(controller.inputs))
    clipped = False
    for i in controller.inputs:
        lo, hi = controller.input_limits[i]
        clipped |= bool(np.any(commands[i] == lo) or np.any(commands[i] == hi))
    return make_run(controller, name, t[k], dev, us, perturbation, bool(disturbance), parameters, clipped)
