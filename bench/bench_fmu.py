#!/usr/bin/env python3
"""Benchmark of the InsectHover FMU (Drosophila, models/drosophila.toml): speed, accuracy, NumPy cross-check.

Run ``python bench/bench_fmu.py [--fmu PATH] [--baseline REV]`` (builds the FMU with pyfmu.build_fmu unless
given, and the baseline FMU from the sources of git revision REV, default main; < 3 min).
Prints 0. before and after: the baseline and this FMU side by side with ratios, 1. speed (x real time),
2. error after 20 wingbeats + step/element trade-off, 3. NumPy speed-up and agreement, summary vs targets.
"""
# 0. Before/after: the baseline FMU (fmu_src of git revision --baseline, built with the same
#    start values) and this one: the speeds of part 1 and the error of part 2 (each against
#    its own 4096-step reference), and this/baseline.
# 1. Speed: free flight, 1 s simulated (~218 wingbeats), output every 1 ms, default settings,
#    small start perturbation (u = 0.01 m/s, q = 2 rad/s); best of 3, for fmpy.simulate_fmu
#    (extract, load, instantiate per call), a FMU2Slave loop instantiated once (doStep +
#    getReal of the 12 body states per 1 ms), its call overhead alone, and one doStep(1 s).
# 2. Accuracy: state after 20 wingbeats vs the same FMU at steps_per_wingbeat = 4096 (2048
#    shown for convergence), e_i = |x_i(t*) - x_ref,i(t*)| / max(max_{t<=t*} |x_ref,i|, floor_i),
#    e = max_i e_i; then a sweep of steps_per_wingbeat x n_blade_elements.
# 3. NumPy: bench/numpy_model.py (docs/model.md equations, the FMU's phase steps) at the
#    default settings over 20 wingbeats: wall time per wingbeat vs the FMU, and e_i vs the FMU.
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy_model as nm  # noqa: E402
from pyfmu import build_fmu, load_species  # noqa: E402
from pyfmu.accuracy import (FLOORS, OUTPUT_INTERVAL, PERTURBATION, REFERENCE_STEPS,  # noqa: E402
                            WINGBEATS as ERROR_WINGBEATS, body_run, error_sample, error_scale, relative_errors,
                            relative_errors_over_time)
from pyfmu.simulate import STATE_UNITS as UNITS  # noqa: E402
from pyfmu.build import _start_values_text, cmake_executable  # noqa: E402
from pyfmu.paths import project_root  # noqa: E402

BODY_STATES = nm.BODY_STATES
STOP_TIME = 1.0                                # [s] simulated in the speed runs
REPEATS = 3                                    # timing: best of
CHECK_STEPS = 2048                             # steps_per_wingbeat of the convergence check of the reference
QUADRATURE_REFERENCES = (16, 32)               # n_blade_elements of the quadrature references
SWEEP_STEPS = (16, 32, 64, 128)
SWEEP_ELEMENTS = (4, 6, 8)
TARGET_SPEED = 60.0                            # simulated s per wall s
TARGET_ERROR = 1e-6
TARGET_SPEEDUP = 300.0                         # FMU over NumPy, wall time per wingbeat
TARGET_AGREEMENT = 1e-10                       # NumPy vs FMU, same equations and sub-steps


# ------------------------------------------------------------------ start values

def fmu_defaults(md) -> dict[str, float]:
    """Start values of every parameter and input in the modelDescription (typed)."""
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: str(s).lower() in ("true", "1")}
    return {v.name: convert[v.type](v.start) for v in md.modelVariables
            if v.causality in ("parameter", "input") and v.start is not None}


def start_values(species, **overrides) -> dict[str, float]:
    """FMU start values: the species' parameters and inputs, the perturbation, overrides."""
    return {**species.fmu_start_values(), **PERTURBATION, **overrides}


def set_start_values(fmu, md, values: dict) -> None:
    """Set start values on an instantiated FMU (before initialization), by variable type."""
    by_name = {v.name: v for v in md.modelVariables}
    reals = [(by_name[k].valueReference, float(v)) for k, v in values.items() if by_name[k].type == "Real"]
    ints = [(by_name[k].valueReference, int(v)) for k, v in values.items() if by_name[k].type == "Integer"]
    bools = [(by_name[k].valueReference, bool(v)) for k, v in values.items() if by_name[k].type == "Boolean"]
    for setter, pairs in ((fmu.setReal, reals), (fmu.setInteger, ints), (fmu.setBoolean, bools)):
        if pairs:
            setter([vr for vr, _ in pairs], [val for _, val in pairs])


def initialize(fmu, md, values: dict) -> None:
    """setupExperiment, start values, initialization mode, as simulate_fmu does."""
    fmu.setupExperiment(startTime=0.0)
    set_start_values(fmu, md, values)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


# ------------------------------------------------------------------ FMU runs

def run_simulate_fmu(fmu: str, values: dict, stop_time: float) -> tuple[float, np.ndarray]:
    """One fmpy.simulate_fmu Co-Simulation run.  Returns (wall time [s], body (K, 12))."""
    t0 = time.perf_counter()
    body = body_run(fmu, values, stop_time)
    return time.perf_counter() - t0, body


def best_simulate_fmu(fmu: str, values: dict, stop_time: float, repeats: int):
    """Best wall time of ``repeats`` simulate_fmu runs, and the (identical) result."""
    runs = [run_simulate_fmu(fmu, values, stop_time) for _ in range(repeats)]
    return min(r[0] for r in runs), runs[0][1]


def low_level_runs(fmu: str, md, values: dict, stop_time: float, repeats: int) -> dict:
    """FMPy's FMU2Slave instantiated once; per repeat: reset, initialize, then time
      loop      doStep + getReal of the 12 body states at every communication point,
      calls     the same calls with communicationStepSize = 0 (the FMU does no model work then:
                FMPy's and the FMI call overhead alone),
      single    one doStep over the whole span (the model without per-step calls).
    Returns best times [s] and the loop's trajectory (K, 12)."""
    t0 = time.perf_counter()
    unzipdir = extract(fmu)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, instanceName="bench",
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    setup = time.perf_counter() - t0
    by_name = {v.name: v for v in md.modelVariables}
    vrs = [by_name[n].valueReference for n in BODY_STATES]
    times = nm.communication_points(stop_time, OUTPUT_INTERVAL)
    body = np.empty((len(times), len(BODY_STATES)))
    best = {"init": math.inf, "loop": math.inf, "calls": math.inf, "single": math.inf}

    def restart():
        t0 = time.perf_counter()
        slave.reset()
        initialize(slave, md, values)
        best["init"] = min(best["init"], time.perf_counter() - t0)

    try:
        for _ in range(repeats):
            restart()
            body[0] = slave.getReal(vrs)
            t0 = time.perf_counter()
            for i in range(len(times) - 1):
                slave.doStep(times[i], times[i + 1] - times[i])
                body[i + 1] = slave.getReal(vrs)
            best["loop"] = min(best["loop"], time.perf_counter() - t0)

            restart()
            t0 = time.perf_counter()
            for i in range(len(times) - 1):
                slave.doStep(times[i], 0.0)
                slave.getReal(vrs)
            best["calls"] = min(best["calls"], time.perf_counter() - t0)

            restart()
            t0 = time.perf_counter()
            slave.doStep(0.0, stop_time)
            best["single"] = min(best["single"], time.perf_counter() - t0)
        single_body = np.array(slave.getReal(vrs))
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return {**best, "setup": setup, "times": times, "body": body, "single_body": single_body}


# ------------------------------------------------------------------ errors

# (the relative errors e_i: pyfmu.accuracy)


# ------------------------------------------------------------------ printing

def print_table(headers: list[str], rows: list[list[str]]) -> None:
    """Right-aligned text table."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))


def section(title: str) -> None:
    print()
    print("=" * 100)
    print(title)
    print("=" * 100)


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


# ------------------------------------------------------------------ the three parts

@dataclass
class Setup:
    """What all parts share: the FMU, its defaults, the start values and the error time."""
    fmu: str
    md: object
    species: object
    defaults: dict
    values: dict
    frequency: float            # [Hz]
    steps0: int                 # default steps_per_wingbeat
    elements0: int              # default n_blade_elements
    k_star: int                 # output sample of the error time
    t_star: float               # [s], first output time >= ERROR_WINGBEATS periods

    @property
    def periods(self) -> float:
        return STOP_TIME * self.frequency

    @property
    def wingbeats_star(self) -> float:
        return self.t_star * self.frequency

    def start(self, **overrides) -> dict:
        return start_values(self.species, **overrides)


def make_setup(fmu_arg: str | None) -> Setup:
    species = load_species("drosophila")
    fmu = str(fmu_arg or build_fmu(species))
    md = read_model_description(fmu)
    defaults = fmu_defaults(md)
    values = start_values(species)
    f = values["frequency"]
    k_star = error_sample(f)
    return Setup(fmu=fmu, md=md, species=species, defaults=defaults, values=values, frequency=f,
                 steps0=int(defaults["steps_per_wingbeat"]), elements0=int(defaults["n_blade_elements"]),
                 k_star=k_star, t_star=k_star * OUTPUT_INTERVAL)


def part_speed(s: Setup) -> dict:
    """1. Free-flight speed through simulate_fmu and the low-level loop."""
    section(f"1. SPEED: free flight, {STOP_TIME:g} s simulated ({s.periods:.0f} wingbeats), default settings")
    wall_sim, body = best_simulate_fmu(s.fmu, s.values, STOP_TIME, REPEATS)
    low = low_level_runs(s.fmu, s.md, s.values, STOP_TIME, REPEATS)
    n_comm = len(low["times"]) - 1

    def row(name, wall):
        speed = STOP_TIME / wall
        return [name, f"{wall * 1e3:.1f}", f"{speed:.1f}", f"{wall / s.periods * 1e6:.1f}",
                f"{speed / TARGET_SPEED:.2f}"]

    print_table(["path", "wall [ms]", "x real time", "us/wingbeat", f"/ {TARGET_SPEED:g}x target"], [
        row("fmpy.simulate_fmu (extract, load, init, loop)", wall_sim),
        row("FMU2Slave loop: doStep + getReal(12) per 1 ms", low["loop"]),
        row("  of which call overhead (doStep(h=0) + getReal)", low["calls"]),
        row("model alone: one doStep(1 s)", low["single"]),
    ])
    print(f"\nFMPy setup outside the loop: extract + load + instantiate {low['setup'] * 1e3:.1f} ms, "
          f"reset + initialize {low['init'] * 1e3:.2f} ms; simulate_fmu minus loop: "
          f"{(wall_sim - low['loop']) * 1e3:.1f} ms per run")
    print(f"per communication step: {low['calls'] / n_comm * 1e6:.1f} us FMPy/FMI call overhead, "
          f"{(low['loop'] - low['calls']) / n_comm * 1e6:.1f} us model "
          f"({low['calls'] / low['loop'] * 100:.0f}% / {(1 - low['calls'] / low['loop']) * 100:.0f}% of the loop)")
    single_diff = (np.abs(low["single_body"] - body[-1]) / error_scale(body, len(body) - 1)).max()
    print(f"low-level loop trajectory bit-identical to simulate_fmu's: {'yes' if np.array_equal(low['body'], body) else 'NO'}; "
          f"one doStep(1 s) ends {single_diff:.1e} (rel.) from the 1-ms run (other sub-steps)")
    print(f"target >= {TARGET_SPEED:g}x real time for the FMU alone (one doStep, issue 12): "
          f"{STOP_TIME / low['single']:.1f}x -> {verdict(STOP_TIME / low['single'] >= TARGET_SPEED)}; through FMPy "
          f"with 1 ms steps (simulate_fmu, its setup and per-call overhead included): {STOP_TIME / wall_sim:.1f}x -> "
          f"{verdict(STOP_TIME / wall_sim >= TARGET_SPEED)}")
    return {"wall_sim": wall_sim, "body": body, **{k: low[k] for k in ("loop", "calls", "single")}}


def part_accuracy(s: Setup, speed: dict) -> dict:
    """2. Error after ERROR_WINGBEATS wingbeats against converged references, and the sweep."""
    section(f"2. ACCURACY: state after {ERROR_WINGBEATS} wingbeats (t* = {s.t_star * 1e3:g} ms = "
            f"{s.wingbeats_star:.2f} periods) vs a converged reference")
    print("e_i = |x_i(t*) - x_ref,i(t*)| / max(max_{0<=t<=t*} |x_ref,i(t)|, floor_i);  overall e = max_i e_i")
    print("floors: " + ", ".join(f"{v:g} {u}" for u, v in FLOORS.items()))
    k = s.k_star
    body = speed["body"]
    quad_ref = max(QUADRATURE_REFERENCES)
    refs = {}
    for n_el in sorted(set(SWEEP_ELEMENTS) | {s.elements0} | set(QUADRATURE_REFERENCES)):
        refs[(REFERENCE_STEPS, n_el)] = run_simulate_fmu(
            s.fmu, s.start(steps_per_wingbeat=REFERENCE_STEPS, n_blade_elements=n_el), s.t_star)[1]
    refs[(CHECK_STEPS, s.elements0)] = run_simulate_fmu(
        s.fmu, s.start(steps_per_wingbeat=CHECK_STEPS, n_blade_elements=s.elements0), s.t_star)[1]
    ref = refs[(REFERENCE_STEPS, s.elements0)]
    columns = {
        f"e default ({s.steps0} st)": relative_errors(body, ref, k),
        f"e {CHECK_STEPS} st": relative_errors(refs[(CHECK_STEPS, s.elements0)], ref, k),
    }
    for n_el in sorted({s.elements0, *QUADRATURE_REFERENCES} - {quad_ref}):
        columns[f"e n={n_el} vs n={quad_ref}"] = relative_errors(
            refs[(REFERENCE_STEPS, n_el)], refs[(REFERENCE_STEPS, quad_ref)], k)
    rows = [[name, UNITS[name], f"{ref[k, i]: .6e}", f"{np.abs(ref[:k + 1, i]).max():.3e}",
             *(f"{e[i]:.2e}" for e in columns.values())] for i, name in enumerate(BODY_STATES)]
    rows.append(["max", "", "", "", *(f"{e.max():.2e}" for e in columns.values())])
    print_table(["state", "unit", "x_ref(t*)", "max|x_ref|", *columns], rows)
    e_default, e_check = (e.max() for e in list(columns.values())[:2])
    print(f"reference: {REFERENCE_STEPS} steps/wingbeat, n_blade_elements = {s.elements0}.  Convergence: the "
          f"{CHECK_STEPS}-step run is {e_check:.1e} from it, {e_default / max(e_check, 1e-300):.0e} times "
          f"below the default's error.")
    print(f"the n=.. columns compare {REFERENCE_STEPS}-step runs with different n_blade_elements: the quadrature "
          f"(model) error, not counted in e default")
    print(f"target e <= {TARGET_ERROR:g}: default {e_default:.2e} -> {verdict(e_default <= TARGET_ERROR)}")

    print(f"\nTrade-off ({STOP_TIME:g} s runs through simulate_fmu, best of {REPEATS}; e at t*; "
          f"'time step' = vs {REFERENCE_STEPS} steps with the same n, 'total' = vs {REFERENCE_STEPS} steps "
          f"and n = {quad_ref}):")
    rows = []
    for n_el in SWEEP_ELEMENTS:
        for steps in SWEEP_STEPS:
            default = (steps, n_el) == (s.steps0, s.elements0)
            if default:
                wall, b = speed["wall_sim"], body
            else:
                wall, b = best_simulate_fmu(s.fmu, s.start(steps_per_wingbeat=steps, n_blade_elements=n_el),
                                               STOP_TIME, REPEATS)
            e_time = relative_errors(b, refs[(REFERENCE_STEPS, n_el)], k).max()
            e_total = relative_errors(b, refs[(REFERENCE_STEPS, quad_ref)], k).max()
            ok = STOP_TIME / wall >= TARGET_SPEED and e_time <= TARGET_ERROR
            rows.append([f"{steps}", f"{n_el}" + (" (default)" if default else ""), f"{STOP_TIME / wall:.1f}",
                         f"{e_time:.2e}", f"{e_total:.2e}", "yes" if ok else "no"])
    print_table(["steps/wingbeat", "n_blade_elements", "x real time", "e time step", "e total",
                 f">= {TARGET_SPEED:g}x and e time step <= {TARGET_ERROR:g}"], rows)
    return {"e_default": e_default}


def part_numpy(s: Setup, speed: dict) -> dict:
    """3. The NumPy model: speed against the FMU and trajectory cross-check."""
    section(f"3. NUMPY MODEL (bench/numpy_model.py): steps_per_wingbeat = {s.steps0}, n_blade_elements = "
            f"{s.elements0}, {s.t_star * 1e3:g} ms ({s.wingbeats_star:.2f} wingbeats)")
    k, body = s.k_star, speed["body"]
    np_values = {**s.defaults, **s.values}
    model = nm.Model.from_values(np_values)
    wall_np = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        _, np_body, _, n_steps, n_rhs = nm.simulate(model, s.t_star, OUTPUT_INTERVAL)
        wall_np = min(wall_np, time.perf_counter() - t0)
    per_wb = {"NumPy": wall_np / s.wingbeats_star,
              "FMU, fmpy.simulate_fmu": speed["wall_sim"] / s.periods,
              "FMU, FMU2Slave loop": speed["loop"] / s.periods,
              "FMU, one doStep (model alone)": speed["single"] / s.periods}
    print_table(["path", "wall per wingbeat [us]", "NumPy time / this"],
                [[name, f"{v * 1e6:.1f}", f"{per_wb['NumPy'] / v:.0f}x"] for name, v in per_wb.items()])
    steps_one_beat, phase = 0, 0.0          # the phase steps of one wingbeat, no communication points
    while phase < 2.0 * np.pi * (1.0 - 1e-12):
        phase += nm.phase_step(model, phase)[0]
        steps_one_beat += 1
    print(f"(NumPy: {wall_np:.2f} s, {n_steps} RK3, RK4 and order-6 steps = {n_rhs} right-hand sides, "
          f"{wall_np / n_rhs * 1e6:.0f} us each; FMU times per wingbeat from the {STOP_TIME:g} s runs)")
    print(f"(steps per wingbeat: {n_steps / s.wingbeats_star:.1f} = {n_steps / s.wingbeats_star / s.steps0:.2f} N "
          f"with {OUTPUT_INTERVAL * 1e3:g} ms communication steps; the phase steps alone give {steps_one_beat} "
          f"= {steps_one_beat / s.steps0:.2f} N)")
    speedup = per_wb["NumPy"] / per_wb["FMU, fmpy.simulate_fmu"]
    speedup_loop = per_wb["NumPy"] / per_wb["FMU, FMU2Slave loop"]
    print(f"target FMU speed-up >= {TARGET_SPEEDUP:g}x: simulate_fmu {speedup:.0f}x, loop {speedup_loop:.0f}x -> "
          f"{verdict(speedup >= TARGET_SPEEDUP)}")

    e_np = relative_errors(np_body, body, k)
    e_np_t = relative_errors_over_time(np_body, body, k)
    rows = [[n, UNITS[n], f"{body[k, i]: .10e}", f"{np_body[k, i]: .10e}", f"{e_np[i]:.2e}", f"{e_np_t[i]:.2e}"]
            for i, n in enumerate(BODY_STATES)]
    rows.append(["max", "", "", "", f"{e_np.max():.2e}", f"{e_np_t.max():.2e}"])
    print("\nCross-check, NumPy vs FMU Co-Simulation (the FMU as reference in e_i; same equations, same sub-steps):")
    print_table(["state", "unit", "FMU x(t*)", "NumPy x(t*)", "e at t*", "max over t<=t*"], rows)
    print(f"agreement <= {TARGET_AGREEMENT:g} at t* and over 0 <= t <= t*: {e_np.max():.1e}, {e_np_t.max():.1e} -> "
          f"{verdict(e_np_t.max() <= TARGET_AGREEMENT)}")
    return {"e_np": e_np_t.max(), "speedup": speedup, "speedup_loop": speedup_loop}


def part_summary(s: Setup, speed: dict, accuracy: dict, numpy_part: dict) -> None:
    section("SUMMARY")
    sp = {name: STOP_TIME / speed[key] for name, key in (("simulate_fmu path", "wall_sim"),
                                                          ("FMU2Slave loop", "loop"),
                                                          ("model alone (one doStep)", "single"))}
    rows = [[f"speed, {name} [x real time]", f"{v:.1f}", f">= {TARGET_SPEED:g}", verdict(v >= TARGET_SPEED)]
            for name, v in sp.items()]
    rows += [
        [f"error after {ERROR_WINGBEATS} wingbeats, default settings", f"{accuracy['e_default']:.2e}",
         f"<= {TARGET_ERROR:g}", verdict(accuracy["e_default"] <= TARGET_ERROR)],
        ["speed-up FMU (simulate_fmu) over NumPy, per wingbeat", f"{numpy_part['speedup']:.0f}x",
         f">= {TARGET_SPEEDUP:g}x", verdict(numpy_part["speedup"] >= TARGET_SPEEDUP)],
        ["speed-up FMU (FMU2Slave loop) over NumPy, per wingbeat", f"{numpy_part['speedup_loop']:.0f}x",
         f">= {TARGET_SPEEDUP:g}x", verdict(numpy_part["speedup_loop"] >= TARGET_SPEEDUP)],
        [f"NumPy vs FMU, max rel. diff over {ERROR_WINGBEATS} wingbeats", f"{numpy_part['e_np']:.2e}",
         f"<= {TARGET_AGREEMENT:g}", verdict(numpy_part["e_np"] <= TARGET_AGREEMENT)],
    ]
    print_table(["quantity", "measured", "target", ""], rows)


def build_baseline(species, revision: str, out: Path) -> str:
    """The FMU from fmu_src of git revision ``revision``, with the species' start values."""
    src = out / "src"
    src.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(project_root()), "archive", revision, "fmu_src"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    start = out / "start_values.txt"
    start.write_text(_start_values_text(species))
    cmake = cmake_executable()
    subprocess.run([cmake, "-S", str(src / "fmu_src"), "-B", str(out / "cmake"), "-DCMAKE_BUILD_TYPE=Release",
                    f"-DINSECT_START_VALUES={start}"], check=True, capture_output=True)
    subprocess.run([cmake, "--build", str(out / "cmake"), "--parallel", "2"], check=True, capture_output=True)
    return str(out / "cmake" / "InsectHover.fmu")


def fmu_figures(s: Setup, fmu: str) -> dict:
    """Speeds [x real time] of the three paths and the error after ERROR_WINGBEATS wingbeats
    (against the same FMU at REFERENCE_STEPS steps per wingbeat) of one FMU at the defaults."""
    md = read_model_description(fmu)
    names = {v.name for v in md.modelVariables}

    def own(values):   # an older FMU set the initial body state by the states' own names
        return {(k[:-len("_start")] if k not in names and k.endswith("_start") else k): v for k, v in values.items()}
    values = own(s.values)
    wall_sim, body = best_simulate_fmu(fmu, values, STOP_TIME, REPEATS)
    low = low_level_runs(fmu, md, values, STOP_TIME, REPEATS)
    ref = run_simulate_fmu(fmu, own(s.start(steps_per_wingbeat=REFERENCE_STEPS)), s.t_star)[1]
    return {"simulate_fmu [x real time]": STOP_TIME / wall_sim, "FMU2Slave loop [x real time]": STOP_TIME / low["loop"],
            "model alone, one doStep [x real time]": STOP_TIME / low["single"],
            f"error after {ERROR_WINGBEATS} wingbeats": relative_errors(body, ref, s.k_star).max()}


def part_before_after(s: Setup, baseline: str, revision: str) -> None:
    section(f"0. BEFORE AND AFTER: baseline (fmu_src of {revision}) and this FMU, default settings")
    before, after = fmu_figures(s, baseline), fmu_figures(s, s.fmu)
    print_table(["quantity", f"before ({revision})", "after (this)", "after / before"],
                [[k, f"{before[k]:.3g}", f"{after[k]:.3g}", f"{after[k] / before[k]:.2f}"] for k in before])
    print(f"(same start values; timings best of {REPEATS}, load average {os.getloadavg()[0]:.2f}: on a loaded "
          f"machine the ratios are the figures to read)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmu", help="benchmark this FMU instead of the one build_fmu() makes (the last line of `hoverfmu build`)")
    parser.add_argument("--baseline", default="main", help="git revision whose fmu_src is the 'before' (default main)")
    args = parser.parse_args()
    wall_start = time.perf_counter()
    s = make_setup(args.fmu)
    print(f"FMU: {s.fmu}")
    print(f"species: {s.species.name}; f = {s.frequency:g} Hz; defaults from modelDescription: steps_per_wingbeat = "
          f"{s.steps0}, n_blade_elements = {s.elements0}")
    print(f"perturbation {PERTURBATION}; output every {OUTPUT_INTERVAL * 1e3:g} ms; timings best of {REPEATS}; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    with tempfile.TemporaryDirectory(prefix="bench-baseline-") as tmp:
        part_before_after(s, build_baseline(s.species, args.baseline, Path(tmp)), args.baseline)
    speed = part_speed(s)
    accuracy = part_accuracy(s, speed)
    numpy_part = part_numpy(s, speed)
    part_summary(s, speed, accuracy, numpy_part)
    print(f"\ntotal benchmark wall time: {time.perf_counter() - wall_start:.1f} s")


if __name__ == "__main__":
    main()
