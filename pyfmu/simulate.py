"""Simulate the FMU through FMPy with constant or time-varying commands and disturbances.

Results are NumPy structured arrays with a ``time`` column and one column per recorded
variable (FMU names, SI units).
"""
from __future__ import annotations

import atexit
import csv
import functools
import shutil
from pathlib import Path
from typing import Callable, Mapping, Sequence, Union

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu

BODY_STATES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
AERO_OUTPUTS = ("aero_force_x", "aero_force_y", "aero_force_z",
                "aero_torque_x", "aero_torque_y", "aero_torque_z")
# The initial body state is set through these parameters (the body-state outputs are calculated
# from them at initialization; SSP tools and co-simulation masters set parameters, not outputs).
START_PARAMETERS = {name: f"{name}_start" for name in BODY_STATES + ("wing_phase",)}
STATE_UNITS = {"x": "m", "y": "m", "z": "m", "u": "m/s", "v": "m/s", "w": "m/s",
               "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s"}

def operating_point(values: Mapping[str, float]) -> dict:
    """The start values with body states given by name (x ... r, wing_phase) renamed to the FMU
    parameters that set them (x_start ... r_start, wing_phase_start); other names unchanged."""
    return {START_PARAMETERS.get(name, name): value for name, value in values.items()}


class SimulationError(RuntimeError):
    """The FMU refused a value or a step; the message is what the FMU logged."""


Signal = Union[float, Callable[[float], float], tuple]
INTERFACES = {"cs": "CoSimulation", "me": "ModelExchange",
              "CoSimulation": "CoSimulation", "ModelExchange": "ModelExchange"}


@functools.lru_cache(maxsize=16)
def _description(path: str, mtime: float):
    return read_model_description(path)


@functools.lru_cache(maxsize=16)
def _extracted(path: str, mtime: float) -> str:
    """The FMU unzipped once per file version (FMPy would unzip it on every run)."""
    directory = extract(path)
    atexit.register(shutil.rmtree, directory, ignore_errors=True)
    return directory


def unzipped(fmu: str | Path) -> str:
    """The directory the FMU is unzipped into, once per file version (for FMU2Slave/FMU2Model)."""
    p = Path(fmu)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: FMU not found (build it with `hoverfmu build`)")
    return _extracted(str(p.resolve()), p.stat().st_mtime)


def set_value(instance, md, name: str, value) -> None:
    """Set one variable of an FMPy FMU2Slave/FMU2Model instance by its type in the model
    description md (Real, Integer or Boolean); an unknown name raises ValueError naming it."""
    var = next((v for v in md.modelVariables if v.name == name), None)
    if var is None:
        raise ValueError(f"the FMU has no variable '{name}'")
    if var.type == "Boolean":
        instance.setBoolean([var.valueReference], [bool(value)])
    elif var.type == "Integer":
        instance.setInteger([var.valueReference], [int(value)])
    else:
        instance.setReal([var.valueReference], [float(value)])


def model_description(fmu: str | Path):
    """The FMU's model description (FMPy), read once per file version; a missing file or one
    that is not an FMU (no zip, no modelDescription.xml) raises an error naming the file."""
    p = Path(fmu)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: FMU not found (build it with `hoverfmu build`)")
    try:
        return _description(str(p.resolve()), p.stat().st_mtime)
    except Exception as exc:   # BadZipFile, KeyError (no modelDescription.xml), XML errors
        raise SimulationError(f"{p}: not an FMU ({type(exc).__name__}: {exc})") from None


def read_input_csv(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Time-varying inputs from a CSV file: a header row ``time,<input>,...`` (a unit in
    brackets after a name, ``time [s]``, is allowed and ignored: values are SI), then rows
    [s, SI] with strictly increasing times; linear in between.  Returns {input: (times,
    values)} for :func:`simulate`.  Every error names the file, and the row or column."""
    import re
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: input file not found")
    lines = path.read_text().splitlines()
    if not lines:
        raise ValueError(f"{path}: empty; the first row must be 'time,<input name>,...'")
    header = [re.sub(r"\s*\[.*\]\s*$", "", h.strip()) for h in lines[0].split(",")]
    if header[0] != "time" or len(header) < 2 or not all(header[1:]):
        raise ValueError(f"{path}: the first row must be 'time,<input name>,...', got '{lines[0]}'")
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise ValueError(f"{path}: column {', '.join(repeated)} named more than once in the header")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(header):
            raise ValueError(f"{path}: row {number} has {len(cells)} values, the header names {len(header)}")
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise ValueError(f"{path}: row {number}: '{line}' is not all numbers") from None
        bad = [header[k] for k, v in enumerate(values) if not np.isfinite(v)]
        if bad:
            raise ValueError(f"{path}: row {number}: non-finite value of {', '.join(bad)}")
        if rows and not values[0] > rows[-1][0]:
            raise ValueError(f"{path}: row {number}: time {cells[0].strip()} s is not after the previous row's "
                             f"{rows[-1][0]!r} s (times must increase strictly; for a step use two close times)")
        rows.append(values)
    if not rows:
        raise ValueError(f"{path}: no data rows after the header")
    data = np.array(rows)
    return {name: (data[:, 0], data[:, k]) for k, name in enumerate(header) if k > 0}


def variables_by_causality(fmu: str | Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for v in model_description(fmu).modelVariables:
        out.setdefault(v.causality, []).append(v.name)
    return out


def _input_table(names: Sequence[str], inputs: Mapping[str, Signal], start: float, stop: float,
                 grid: np.ndarray) -> np.ndarray:
    """FMPy input array: one row per time, linear interpolation between rows."""
    times = {start, stop}
    for name, sig in inputs.items():
        if isinstance(sig, tuple):
            t, _ = sig
            times.update(np.asarray(t, float).tolist())
        elif callable(sig):
            times.update(grid.tolist())
    t_all = np.array(sorted(times))
    table = np.zeros(len(t_all), dtype=[("time", float)] + [(n, float) for n in inputs])
    table["time"] = t_all
    for name, sig in inputs.items():
        if isinstance(sig, tuple):
            t, val = (np.asarray(a, float) for a in sig)
            if t.ndim != 1 or t.shape != val.shape or np.any(np.diff(t) < 0):
                raise ValueError(f"input '{name}': give (times, values) as two 1-D arrays of equal length, times ascending")
            table[name] = np.interp(t_all, t, val)
        elif callable(sig):
            table[name] = [float(sig(tt)) for tt in t_all]
        else:
            table[name] = float(sig)
        if not np.all(np.isfinite(table[name])):
            raise ValueError(f"input '{name}': non-finite values")
    return table


def simulate(fmu: str | Path, stop_time: float, *, interface: str = "cs", start_time: float = 0.0,
             output_interval: float | None = None, inputs: Mapping[str, Signal] | None = None,
             initial: Mapping[str, float] | None = None, parameters: Mapping[str, float] | None = None,
             outputs: Sequence[str] | None = None, relative_tolerance: float = 1e-8,
             steps_per_wingbeat: int | None = None) -> np.ndarray:
    """Simulate the InsectHover FMU and return the recorded variables.

    stop_time, start_time, output_interval  [s]
    interface   "cs" (Co-Simulation, the FMU's Runge-Kutta steps) or "me" (Model Exchange, FMPy's CVode)
    inputs      FMU input name -> constant, callable f(t), or (times, values) (linear in between)
    initial     initial body state (x, y, z [m], u, v, w [m/s], phi, theta, psi [rad],
                p, q, r [rad/s]) and wing_phase [rad], set through the FMU parameters
                x_start ... r_start and wing_phase_start
    parameters  FMU parameter start values (mass, tethered, n_blade_elements, ...)
    outputs     names to record (default: the 12 body states)
    """
    md = model_description(fmu)
    by_name = {v.name: v for v in md.modelVariables}
    fmi_type = INTERFACES.get(interface)
    if fmi_type is None:
        raise ValueError(f"interface '{interface}': use 'cs' or 'me'")
    if not stop_time > start_time:
        raise ValueError(f"stop_time {stop_time} must be after start_time {start_time}")
    inputs = dict(inputs or {})
    start_values: dict[str, float] = {}
    for name in inputs:
        if name not in by_name or by_name[name].causality != "input":
            raise ValueError(f"unknown input '{name}'; inputs are: {', '.join(variables_by_causality(fmu)['input'])}")
    for name, value in (initial or {}).items():
        if name not in BODY_STATES + ("wing_phase",):
            raise ValueError(f"initial: '{name}' is not a body state ({', '.join(BODY_STATES)}, wing_phase)")
        start_values[START_PARAMETERS[name]] = float(value)
    for name, value in (parameters or {}).items():
        if name not in by_name or by_name[name].causality != "parameter":
            raise ValueError(f"unknown parameter '{name}'")
        start_values[name] = value
    if steps_per_wingbeat is not None:
        start_values["steps_per_wingbeat"] = int(steps_per_wingbeat)
    outputs = list(outputs or BODY_STATES)
    for name in outputs:
        if name not in by_name:
            raise ValueError(f"unknown output variable '{name}'")
    if output_interval is None:
        output_interval = (stop_time - start_time) / 500
    grid = np.arange(start_time, stop_time + 0.5 * output_interval, output_interval)
    # Constant inputs become start values; a time-varying one also starts at its first value,
    # so that the command filters start settled (no transient from the FMU's default).
    varying = {k: s for k, s in inputs.items() if callable(s) or isinstance(s, tuple)}
    for name, sig in inputs.items():
        if name not in varying:
            start_values[name] = float(sig)
    table = None
    if varying:
        # FMPy wants every input in the table: the others stay at their start values
        signals = {v.name: start_values.get(v.name, float(v.start))
                   for v in md.modelVariables if v.causality == "input"}
        signals.update(varying)
        table = _input_table(list(signals), signals, start_time, stop_time, grid)
        for name in varying:
            start_values[name] = float(table[name][0])
    messages: list[str] = []

    def collect(component, instance, status, category, message):
        if status >= 1:  # warnings and errors
            messages.append(message.decode("utf-8", "replace"))

    try:
        path = Path(fmu).resolve()
        return simulate_fmu(_extracted(str(path), path.stat().st_mtime), fmi_type=fmi_type, start_time=start_time, stop_time=stop_time,
                            output_interval=output_interval, start_values=start_values, input=table,
                            output=outputs, relative_tolerance=relative_tolerance, validate=False,
                            logger=collect)
    except Exception as exc:
        if not messages:
            raise
        raise SimulationError(f"{Path(fmu).name}: " + "; ".join(messages)) from exc


def trim_start(fmu: str | Path, species) -> tuple[dict[str, float], dict[str, float]]:
    """(inputs, initial) of the hover trim on the flapping orbit, for :func:`simulate`: the
    kinematic commands (collective stroke amplitude and offset for no drift, the species' AoA
    and frequency; ``pyfmu.sampled.sampled_trim`` from the averaged trim) and the orbit's body
    state at wingbeat phase 0 (x, y, z = 0).  Started there (wing_phase 0), the body repeats
    the orbit wingbeat after wingbeat: it hovers.  species: a key, a path or a Species."""
    from .averaged import AveragedModel
    from .hover import trim
    from .sampled import sampled_trim
    from .species import Species, load_species
    sp = species if isinstance(species, Species) else load_species(species)
    averaged = trim(AveragedModel(fmu))
    tr = sampled_trim(fmu, averaged.inputs, sp.wing_length)
    return {k: float(v) for k, v in tr.inputs.items()}, {k: float(v) for k, v in tr.states.items()}


def csv_header(names: Sequence[str], units: Mapping[str, str] | None = None) -> list[str]:
    """Column titles ``name [unit]`` (SI, angles in rad) for the FMU's variables; ``units``
    adds or overrides units (e.g. from the model description); a name with no known unit is
    left bare."""
    known = {"time": "s", **STATE_UNITS, **{n: ("N" if "force" in n else "N m") for n in AERO_OUTPUTS},
             **(units or {})}
    return [f"{n} [{known[n]}]" if known.get(n) else n for n in names]


def write_csv(result: np.ndarray, path: str | Path, units: Mapping[str, str] | None = None) -> Path:
    """Write a result array as CSV with a header row ``name [unit]`` (SI units, angles in rad;
    :func:`csv_header`), one row per output time."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(csv_header(result.dtype.names, units))
        for row in result:
            w.writerow([repr(float(x)) for x in row])
    return path


def plot_states(result: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Plot the recorded body states (angles in degrees, as the labels say) into a PNG/PDF."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in BODY_STATES if n in result.dtype.names]
    if not names:
        raise ValueError("plot_states: the result holds no body state")
    cols = 3
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.4 * rows), sharex=True, squeeze=False)
    t_ms = result["time"] * 1e3
    for ax, name in zip(axes.flat, names):
        unit = STATE_UNITS[name]
        y = result[name]
        if unit.startswith("rad"):
            y, unit = np.degrees(y), unit.replace("rad", "deg")
        ax.plot(t_ms, y, lw=1)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [ms]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
