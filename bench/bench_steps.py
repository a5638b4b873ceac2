#!/usr/bin/env python3
"""The CS time-step error after 20 wingbeats from several starts, across steps_per_wingbeat.

Run ``python bench/bench_steps.py [--fmu PATH] [--steps 64 72 80] [--elements 8]`` from the
project root (builds the Drosophila FMU with pyfmu.build_fmu unless given; about 10 s per
number of elements). For each start it prints e = max_i e_i, bench/bench_fmu.py's error (the
state after 20 wingbeats against the same FMU at 4096 steps per wingbeat, relative to each
state's range with its floor), at each steps_per_wingbeat, and with --quadrature the
quadrature (model) error of the 4096-step run against n_blade_elements = 32.

Why several starts: the error is not monotone in the step and converges more slowly than the
methods' orders until N is in the hundreds (try --steps 72 144 288 576): near each stroke
reversal every blade element's velocity passes close to zero at a time of its own, set by the
body's velocity, and its force turns through all angles of attack within microseconds, inside
a step. So a default chosen on the benchmark's start alone can be lucky, and the lateral
starts (sideslip, roll-yaw), whose yaw angle nothing restores, have the largest errors
(docs/model.md, "Integration").  The starts and the error are pyfmu.accuracy's.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_fmu as bf  # noqa: E402
from pyfmu import build_fmu, load_species  # noqa: E402
from pyfmu.accuracy import (OUTPUT_INTERVAL, REFERENCE_STEPS, STARTS, body_run, error_sample,  # noqa: E402
                            relative_errors, step_errors)

def errors(fmu: str, species, start: dict, steps: list[int], n_el: int,
           quadrature: bool) -> tuple[list[float], float | None]:
    """Time-step errors at each steps_per_wingbeat and optionally the quadrature error."""
    e = [x.max() for x in step_errors(fmu, species, start, steps, n_el)]
    q = None
    if quadrature:
        k = error_sample(species.frequency)
        def run(elements):
            values = {**species.fmu_start_values(), **start, "steps_per_wingbeat": REFERENCE_STEPS,
                      "n_blade_elements": elements}
            return body_run(fmu, values, k * OUTPUT_INTERVAL)
        q = relative_errors(run(n_el), run(32), k).max()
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
    headers = ["n_blade_elements", "start", *(f"e N={n}" for n in args.steps)]
    if args.quadrature:
        headers.append("quadrature e (n vs 32)")
    rows = []
    for n_el in args.elements:
        for name, start in STARTS.items():
            e, q = errors(fmu, species, start, args.steps, n_el, args.quadrature)
            rows.append([str(n_el), name, *(f"{x:.2e}" for x in e), *([f"{q:.2e}"] if q is not None else [])])
    bf.print_table(headers, rows)


if __name__ == "__main__":
    main()
