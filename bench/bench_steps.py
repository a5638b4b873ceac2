#!/usr/bin/env python3
"""The CS time-step error after 20 wingbeats from several starts, across steps_per_wingbeat.

Run ``python bench/bench_steps.py [--fmu PATH] [--steps 64 72 80] [--elements 8]`` from the
project root (builds the Drosophila FMU with pyfmu.build_fmu unless given; about 10 s per
number of elements). For each start it prints e = max_i e_i, bench/bench_fmu.py's error (the
state after 20 wingbeats against the same FMU at 4096 steps per wingbeat, relative to each
state's range with its floor), at each steps_per_wingbeat, and with --quadrature the
quadrature (model) error of the 4096-step run against n_blade_elements = 32.

Why several starts: the error is not monotone in the step (near the stroke reversals an
element's velocity passes zero inside an RK4 step, where the force is only C^3, and where
that falls moves with N), so a default chosen on the benchmark's start alone can be lucky.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_fmu as bf  # noqa: E402
from pyfmu import build_fmu, load_species  # noqa: E402

#: Initial body states [m/s, rad/s] (FMU *_start parameters); "bench" is bench_fmu.py's.
STARTS = {
    "bench": dict(u_start=0.01, q_start=2.0),
    "rest": dict(u_start=0.0, q_start=0.0),
    "sideslip": dict(v_start=0.01, p_start=2.0),
    "pitch5": dict(u_start=0.02, q_start=5.0),
    "roll-yaw": dict(w_start=-0.01, p_start=-3.0, r_start=1.0),
}


def errors(fmu: str, species, start: dict, steps: list[int], n_el: int, k: int, t: float,
           quadrature: bool) -> tuple[list[float], float | None]:
    """Time-step errors at each steps_per_wingbeat and optionally the quadrature error."""
    def run(n_steps, elements):
        values = bf.start_values(species, steps_per_wingbeat=n_steps, n_blade_elements=elements, **start)
        return bf.run_simulate_fmu(fmu, values, t)[2]
    ref = run(bf.REFERENCE_STEPS, n_el)
    e = [bf.relative_errors(run(n, n_el), ref, k).max() for n in steps]
    q = bf.relative_errors(ref, run(bf.REFERENCE_STEPS, 32), k).max() if quadrature else None
    return e, q


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmu", help="this FMU instead of the one build_fmu() makes")
    parser.add_argument("--steps", type=int, nargs="+", default=[64, 72, 80], help="steps_per_wingbeat values")
    parser.add_argument("--elements", type=int, nargs="+", default=[8], help="n_blade_elements values")
    parser.add_argument("--quadrature", action="store_true", help="also the error of n elements against 32")
    args = parser.parse_args()
    species = load_species("drosophila")
    fmu = str(args.fmu or build_fmu(species))
    k = math.ceil(bf.ERROR_WINGBEATS / species.frequency / bf.OUTPUT_INTERVAL - 1e-9)
    t = k * bf.OUTPUT_INTERVAL
    headers = ["n_blade_elements", "start", *(f"e N={n}" for n in args.steps)]
    if args.quadrature:
        headers.append("quadrature e (n vs 32)")
    rows = []
    for n_el in args.elements:
        for name, start in STARTS.items():
            e, q = errors(fmu, species, start, args.steps, n_el, k, t, args.quadrature)
            rows.append([str(n_el), name, *(f"{x:.2e}" for x in e), *([f"{q:.2e}"] if q is not None else [])])
    bf.print_table(headers, rows)


if __name__ == "__main__":
    main()
