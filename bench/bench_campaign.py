"""Campaign throughput: closed-loop runs per second in this process, on one Dask worker and on
two, side by side in one run, with the ratios.

    python3 bench/bench_campaign.py [CONTROLLER.json] [--samples N] [--wingbeats W] [--repeat R]

The same plan (seeded samples x every verify scenario) runs in each configuration; clusters are
started and warmed up (imports, the FMU written on each worker) before the clock starts.
Beside them the same plan split over one and two plain processes (multiprocessing, no Dask):
their ratio is what the two cores give two independent jobs (on a machine whose cores share
caches, memory bandwidth or a physical core, less than 2), the ceiling of any scale-out here.
Dask's overhead is the wall time (times the workers) beyond the tasks' own compute time
(Dask's task stream), as a fraction of that compute time; the target is a speed-up of at least 1.8 from the second worker and an
overhead below 10%.  The numbers depend on what else the machine is running (os.getloadavg is
printed); on a shared machine take the best of --repeat runs.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from design import campaign as C  # noqa: E402


def _controller(path: str | None) -> Path:
    if path:
        return Path(path)
    from pyfmu.cli import main
    out = Path(tempfile.mkdtemp()) / "lqr.json"
    main(["design", "lqr", "--out", str(out)])
    return out


def _cpu_share(rows) -> float:
    """CPU time over wall time of the runs: 1 when each process had a core to itself; below 1
    when the machine's other jobs took the cores (then the speed-up says nothing of Dask)."""
    return sum(r["run_cpu_seconds"] for r in rows) / sum(r["run_seconds"] for r in rows)


def _warm(ctx, plan, scenarios) -> None:
    """Imports and the FMU on disk in a pool process (outside the timings)."""
    C.run_batch(ctx, plan[:1], scenarios[:1])


def _plain_processes(ctx, plan, scenarios, n: int, repeat: int) -> float:
    """Best wall time [s] of the plan split into n consecutive parts run by n plain processes at
    once (multiprocessing, no Dask): what the cores give two independent jobs, the ceiling of
    any scale-out on this machine."""
    import multiprocessing
    parts = [list(g) for g in C.batches(plan, n, per_task=-(-len(plan) // n))]
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        pool.starmap(_warm, [(ctx, plan, scenarios)] * n)
        best = float("inf")
        for _ in range(repeat):
            t = time.perf_counter()
            pool.starmap(C.run_batch, [(ctx, part, scenarios) for part in parts])
            best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("controller", nargs="?")
    # the campaign's own run length: since the FMU got faster a 40-wingbeat run takes about 20 ms, and
    # the per-task costs the benchmark is meant to expose weigh more than in the runs users make
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--wingbeats", type=int, default=C.DEFAULT_WINGBEATS)
    p.add_argument("--repeat", type=int, default=2)
    args = p.parse_args()
    import logging
    from dask.distributed import Client, LocalCluster, get_task_stream

    controller, species, ctx = C.prepare(_controller(args.controller), wingbeats=args.wingbeats)
    scenarios = C.all_scenarios()
    plan = C.draw_samples(species, args.samples, 0, controller.delay)
    n_runs = len(plan) * len(scenarios)
    print(f"# {n_runs} runs ({len(plan)} samples x {len(scenarios)} scenarios, {args.wingbeats} wingbeats each); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared machine: other jobs compete)")

    C.run_batch(ctx, plan[:1], scenarios[:1])                  # warm up this process
    best = {}
    for _ in range(args.repeat):
        t = time.perf_counter()
        rows = C.run_batch(ctx, plan, scenarios)
        wall = time.perf_counter() - t
        if wall < best.get("in-process", (1e9,))[0]:
            best["in-process"] = (wall, wall, _cpu_share(rows))
    lost = sum(not r["flown"] for r in rows)
    if lost:
        print(f"# {lost} of the {n_runs} runs not flown (their plant's own hover was lost: nothing to compute); "
              "a design that holds its plants, e.g. lqr --delay-range, measures the runs rather than the per-task cost")
    # one cluster at a time (an idle second cluster's processes would share the cores), started
    # and warmed up (imports, the FMU written on each worker) before the clock starts
    for w in (1, 2):
        cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        client = Client(cluster.scheduler_address)
        try:
            client.run(lambda: None)
            C.run_plan(ctx, plan[:w], scenarios[:1], client=client, per_task=1, progress=False)
            for _ in range(args.repeat):
                with get_task_stream(client) as stream:
                    rows, wall, _ = C.run_plan(ctx, plan, scenarios, client=client, progress=False)
                tasks = sum(ss["stop"] - ss["start"] for task in stream.data for ss in task["startstops"]
                            if ss["action"] == "compute")
                if wall < best.get(w, (1e9,))[0]:
                    best[w] = (wall, tasks, _cpu_share(rows))
        finally:
            client.close()
            cluster.close()

    plain = {n: _plain_processes(ctx, plan, scenarios, n, args.repeat) for n in (1, 2)}

    serial_wall = best["in-process"][0]
    print(f"{'configuration':<14} {'wall [s]':>9} {'runs/s':>8} {'task compute [s]':>17} {'CPU share of runs':>18}")
    for key, label in (("in-process", "in-process"), (1, "1 worker"), (2, "2 workers")):
        wall, tasks, share = best[key]
        print(f"{label:<14} {wall:9.2f} {n_runs / wall:8.1f} {tasks:17.2f} {share:18.2f}")
    (w1, t1, _), (w2, t2, _) = best[1], best[2]
    ceiling = plain[1] / plain[2]
    print(f"speed-up from the second worker: {w1 / w2:.2f}x (target >= 1.8); two plain processes without Dask "
          f"(multiprocessing, the same split): {ceiling:.2f}x ({plain[1]:.2f} s -> {plain[2]:.2f} s), the most the "
          f"cores give; Dask reaches {w1 / w2 / ceiling:.0%} of it")
    print(f"Dask overhead: one worker {(w1 - t1) / t1:.1%}, two workers {(2 * w2 - t2) / t2:.1%} of the tasks' compute "
          f"time (wall x workers beyond it; target < 10%); one worker against in-process {w1 / serial_wall - 1:+.1%}")
    print(f"tasks' compute time on two workers vs one: {t2 / t1:.2f} (above 1: the two processes slow each other, "
          f"e.g. other jobs on the cores); load average now {os.getloadavg()[0]:.2f}")

if __name__ == "__main__":
    main()
