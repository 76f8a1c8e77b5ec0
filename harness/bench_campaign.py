"""Campaign benchmark: `python -m harness.bench_campaign [--runs N] [--json PATH]`.

Prints numbers, passes nothing: a 24 s closed-form flight's wall time against the issue's
50 ms target, runs per second of every campaign controller in one process, and the
speed-up of 2 Dask workers over 1 on the same tasks, all measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

from harness import campaign as C


def flight_time_s(repeat: int) -> list[float]:
    """Wall time of the whole closed loop of static-2d with cbf-eb (24 s simulated)."""
    from harness import scenario
    from harness.simulate import simulate
    sc = scenario.load("static-2d")
    return [simulate(sc, "cbf-eb").execution_s for _ in range(repeat)]


def tasks(runs: int, controller: str) -> list[C.Task]:
    fams = ("static-2d", "moving-2d", "head-on-2d") if not C.flies(controller, 3) \
        else C.FAMILIES
    out = []
    for i in range(runs):
        fam = fams[i % len(fams)]
        sc, _ = C.generate(fam, 0, i)
        out.append(C.Task(sc.name, fam, controller, C.scenario_toml(sc)))
    return out


def throughput(runs: int) -> dict[str, float]:
    """Runs per second of each default campaign controller, one process, no pool."""
    rates = {}
    for c in C.CONTROLLERS:
        ts = tasks(runs, c)
        t0 = time.perf_counter()
        for t in ts:
            C.run_one(t.text, t.controller)
        rates[c] = runs / (time.perf_counter() - t0)
    return rates


def _warm() -> None:
    """Load the compiled controllers in a worker before the clock starts."""
    from harness.simulate import Airframe
    Airframe("cbf-eb", 2)


def dask_speedup(runs: int) -> dict[str, float]:
    """Wall time of the same closed-form runs on a LocalCluster of 1 and of 2 worker
    processes (one thread each; each worker loads the cached build first)."""
    from distributed import Client, LocalCluster
    ts = tasks(runs, "cbf-eb")
    wall = {}
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.run(_warm)
            t0 = time.perf_counter()
            for _ in C.execute(ts, scheduler=client):
                pass
            wall[n] = time.perf_counter() - t0
    return {"runs": runs, "wall_1_worker_s": wall[1], "wall_2_workers_s": wall[2],
            "speedup": wall[1] / wall[2]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.bench_campaign", description=__doc__)
    ap.add_argument("--runs", type=int, default=6, help="runs per controller (throughput)")
    ap.add_argument("--repeat", type=int, default=3, help="timed closed-form flights")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    flights = flight_time_s(args.repeat)
    med = statistics.median(flights)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(f"24 s closed-form flight (static-2d, cbf-eb): median {med * 1e3:.0f} ms of "
          f"{len(flights)} = {24.0 / med:.1f}× real time; target 50 ms: {med / 0.05:.0f}× "
          f"slower than the target")
    rates = throughput(args.runs)
    for c, r in rates.items():
        print(f"throughput {c:>12}: {r:.3f} runs/s in one process ({args.runs} runs)")
    out = {"flight_s": flights, "flight_median_s": med, "runs_per_s": rates}
    if not args.no_dask:
        d = dask_speedup(2 * args.runs)
        print(f"Dask LocalCluster, {d['runs']} cbf-eb runs: 1 worker {d['wall_1_worker_s']:.1f} s,"
              f" 2 workers {d['wall_2_workers_s']:.1f} s, speed-up {d['speedup']:.2f}× "
              f"(on {os.cpu_count()} cores shared with other work)")
        out["dask"] = d
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
