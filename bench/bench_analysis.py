"""Benchmark of the hover analysis: trim plus full numeric linearization, and the Floquet
monodromy, for Drosophila (targets: <= 2 s and <= 10 s wall on this machine).

    python bench/bench_analysis.py        # prints a table of wall times (best of 3) and ratios
"""
from __future__ import annotations

import time

from pyfmu import build_fmu, load_species
from pyfmu.averaged import AveragedModel
from pyfmu.floquet import floquet
from pyfmu.hover import linearize, trim


def best_of(n, func):
    times, result = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - t0)
    return min(times), result


def main() -> None:
    sp = load_species("drosophila")
    fmu = build_fmu(sp)

    def trim_and_linearize():
        with AveragedModel(fmu) as model:
            tr = trim(model)
            return tr, linearize(model, tr), model.n_phase

    t_lin, (tr, lin, n_phase) = best_of(3, trim_and_linearize)
    def floquet_anew():          # floquet() keeps its results: time the computation, not the cache
        floquet.cache_clear()
        return floquet(fmu, tr.inputs, sp.wing_length)
    t_flo, fl = best_of(3, floquet_anew)
    rows = [("trim + linearization (A 12x12, B 12x9, Bw 12x6)", t_lin, 2.0,
             f"{n_phase} phases per average"),
            ("Floquet: periodic orbit + monodromy 8x8", t_flo, 10.0, f"{fl.runs} one-wingbeat FMU runs")]
    print(f"{'task':<50} {'wall [s]':>9} {'target [s]':>11} {'target/wall':>12}  notes")
    for name, t, target, note in rows:
        print(f"{name:<50} {t:9.3f} {target:11.1f} {target / t:12.1f}  {note}")


if __name__ == "__main__":
    main()
