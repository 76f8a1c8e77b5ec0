"""Campaign benchmark: `python -m harness.bench_campaign [--runs N] [--json PATH]`.

Prints numbers, passes nothing: the wall time of a 24 s flight on the step path (one
Python step per physics period) and on the fast path (the generated closed loop; an MPC's
plant one control period per call), their ratio and the 50 ms target for the
closed form; runs per second of every campaign controller in one process; and the
speed-up of 2 Dask workers over 1 on the same tasks, all measured in the same run.

`--baseline DIR` also times the closed form's fast path in another tree of the project
(a `git worktree` or `git archive` of the revision to compare with), in subprocesses that
alternate with this checkout's, round by round, so both see the same machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

from harness import campaign as C

TARGET_S = 0.05  # a 24 s closed-form flight (the target: about 500× real time, one core)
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


# One process's closed-form fast-path flights, as JSON: simulate()'s execution_s (what
# the target is about) and the wall time of simulate() and metrics.summary() together.
# Only the API every revision has, so that it times a baseline checkout as well.
_FAST_FLIGHTS = """
import json, sys, time
from harness import metrics, scenario
from harness.simulate import simulate
out = {}
for key in sys.argv[2:]:
    name, controller = key.split("/")
    sc = scenario.load(name)
    for _ in range(2):  # compiled code loaded, the heap grown to a flight's arrays
        simulate(sc, controller)
    rows = out[key] = {"execution_s": [], "end_to_end_s": []}
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        res = simulate(sc, controller)
        metrics.summary(res)
        rows["end_to_end_s"].append(time.perf_counter() - t0)
        rows["execution_s"].append(res.execution_s)
print(json.dumps(out))
"""


def fast_flights_ab(baseline: Path, rounds: int, repeat: int) -> dict:
    """The closed form's fast-path flights of FLIGHTS in the baseline checkout and in this
    one, `repeat` a process, the two alternating for `rounds` rounds; every flight's times,
    by checkout and flight."""
    here = Path(__file__).resolve().parents[1]
    keys = [f"{n}/{c}" for n, c in FLIGHTS if c.startswith("cbf")]
    out = {"baseline": {}, "this": {}}
    for _ in range(rounds):
        for label, tree in (("baseline", baseline), ("this", here)):
            env = os.environ | {"PYTHONPATH": str(tree)}
            run = subprocess.run([sys.executable, "-c", _FAST_FLIGHTS, str(repeat), *keys],
                                 env=env, cwd=tree, capture_output=True, text=True)
            if run.returncode:
                raise RuntimeError(f"timing {tree} failed:\n{run.stderr}")
            for key, rows in json.loads(run.stdout).items():
                acc = out[label].setdefault(key, {k: [] for k in rows})
                for k, v in rows.items():
                    acc[k] += v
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
    ap.add_argument("--baseline", type=Path, help="checkout to compare the fast path with")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --baseline")
    args = ap.parse_args(argv)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    out = {}
    if args.baseline:
        ab = out["baseline_ab"] = fast_flights_ab(args.baseline, args.rounds, args.repeat)
        for key, new in ab["this"].items():
            old = ab["baseline"][key]
            line = ", ".join(f"{k} {statistics.median(old[k]) * 1e3:.1f} → "
                             f"{statistics.median(new[k]) * 1e3:.1f} ms "
                             f"({statistics.median(old[k]) / statistics.median(new[k]):.2f}×)"
                             for k in new)
            print(f"fast path {key}, baseline → this checkout (medians of "
                  f"{len(new['execution_s'])} flights each, alternating): {line}")
        print(f"load average after the comparison: {os.getloadavg()[0]:.2f}")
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
    out |= {"flight_s": flights, "target_s": TARGET_S, "runs_per_s": rates}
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
