"""Campaign benchmark: `python -m harness.bench_campaign [--runs N] [--json PATH]`.

Prints numbers, passes nothing: the wall time of a 24 s flight on the step path (one
Python step per physics period) and on the fast path (the generated closed loop; an MPC's
plant one control period per call), their ratio and the issue's 50 ms target for the
closed form; runs per second of every campaign controller in one process; and the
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

TARGET_S = 0.05  # a 24 s closed-form flight (issue: ≥ 500× real time, one core)
FLIGHTS = (("static-2d", "cbf-eb"), ("cluttered-3d", "cbf-eb"), ("static-2d", "mpc-dc"))


def flight_times_s(repeat: int) -> dict[str, dict[str, list[float]]]:
    """Wall time of the whole closed loop of each of FLIGHTS (24 s simulated), on the
    step path and on the fast path, `repeat` times each (the step path once in 3D: 4 s)."""
    from harness import scenario
    from harness.simulate import simulate
    out = {}
    for name, controller in FLIGHTS:
        sc = scenario.load(name)
        simulate(sc, controller)  # load the compiled code before the clock starts
        out[f"{name}/{controller}"] = {
            path: [simulate(sc, controller, fast=fast).execution_s
                   for _ in range(1 if sc.dim == 3 and not fast else repeat)]
            for path, fast in (("step", False), ("fast", True))}
    return out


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
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    flights = flight_times_s(args.repeat)
    for key, paths in flights.items():
        step, fast = (statistics.median(paths[p]) for p in ("step", "fast"))
        target = (f"; target {TARGET_S * 1e3:.0f} ms: {fast / TARGET_S:.2f}× the target"
                  if "cbf" in key else "")
        print(f"24 s flight {key}: step path {step * 1e3:.0f} ms, fast path "
              f"{fast * 1e3:.1f} ms (median of {len(paths['fast'])}) = {step / fast:.1f}× "
              f"faster, {24.0 / fast:.0f}× real time{target}")
    rates = throughput(args.runs)
    for c, r in rates.items():
        print(f"throughput {c:>12}: {r:.3f} runs/s in one process ({args.runs} runs)")
    out = {"flight_s": flights, "target_s": TARGET_S, "runs_per_s": rates}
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
