"""`quadcbf` command line: a thin shell over functions of the same names."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from harness.controllers import CONTROLLERS, MPC_SOLVERS, PREDICTIONS
from harness.generated import GENERATED


def _overrides(pairs: list[str]) -> dict[str, float]:
    out = {}
    for p in pairs:
        name, sep, value = p.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"--set expects NAME=NUMBER, got {p!r}") from None
    return out


def cmd_bench_flood(args) -> int:
    from harness.flood import bench_flood
    if not (args.seconds > 0 and args.rate > 0):
        raise ValueError("--seconds and --rate must be > 0")
    bench_flood(args.seconds, args.rate, args.controller, args.rt_priority)
    return 0


def cmd_generate(args) -> int:
    from codegen.emit import drift, generate
    if args.out is None:
        raise ValueError("the generated package is not installed: give --out generated")
    if args.check:
        differ = drift(args.out)
        if differ:
            print(f"{args.out} differs from a fresh generation: {', '.join(differ)}")
            return 1
        print(f"{args.out} is in sync with codegen/")
        return 0
    print(f"wrote {generate(args.out)}")
    return 0


def cmd_simulate(args) -> int:
    from harness import report, scenario
    from harness.simulate import replay, simulate
    sc = scenario.load(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # before the flight: a bad --out fails at once
    kw = {"overrides": _overrides(args.set), "solver": args.solver,
          "prediction": args.prediction}
    res = simulate(sc, args.controller, **kw)
    run = report.run_json(res)
    if args.check_integration:
        run["integration_check_max_position_change_m"] = float(
            abs(replay(res, 2) - res.position).max())
    m = run["metrics"]
    d = m["decision_time_s"]
    if "fallbacks" in m:
        print(f"solver {res.solver}: status {m['solver_status']}, fallbacks {m['fallbacks']}")
    print(f"{sc.name} / {args.controller}: MAE {m['mae']:.4f} m  MSE {m['mse']:.4f} m²  "
          f"MSM {m['msm']:.4f} m  OS {m['os']:.4f} m  collisions {run['collisions']}")
    print(f"decision time [µs]: median {d['median'] * 1e6:.2f}  p95 {d['p95'] * 1e6:.2f}  "
          f"p99 {d['p99'] * 1e6:.2f}  max {d['max'] * 1e6:.2f}  mean {d['mean'] * 1e6:.2f}; "
          f"execution {m['execution_time_s']:.3f} s")
    if "integration_check_max_position_change_m" in run:
        print(f"plant substep halved: max position change "
              f"{run['integration_check_max_position_change_m']:.2e} m")
    stem = out / f"{sc.name}_{args.controller}"
    report.write_csv(res, stem.with_suffix(".csv"))
    report.plot_run(res, stem.with_suffix(".png"))
    figures = f"{stem}.png" + (f" and {stem}_clearance.png" if sc.obstacles else "")
    print(f"wrote {stem}.csv, {figures}")
    if args.json:
        report.write_json(run, args.json)
        print(f"wrote {args.json}")
    return 0


def cmd_campaign(args) -> int:
    from harness.campaign import campaign
    s = campaign(args.out, per_family=args.per_family, families=args.families.split(","),
                 controllers=args.controllers.split(","), seed=args.seed,
                 scenarios=args.scenarios, workers=args.workers, scheduler=args.scheduler,
                 progress=not args.no_progress)
    print((args.out / "summary.md").read_text())
    print(f"{s['runs_finished']} of {s['runs_total']} runs in {args.out / 'runs.csv'}")
    return 0


def cmd_reproduce(args) -> int:
    from harness.reproduce import reproduce
    s = reproduce(args.out)
    print((Path(args.out) / "tables.md").read_text())
    return 0 if all(c["held"] for c in s["claims"]) or not args.strict else 1


def cmd_profile(args) -> int:
    from harness.embedded import missing_tools
    from harness.profile import TARGETS, profile
    targets = tuple(args.target or TARGETS)
    if args.target and set(targets) - {"host"} and missing_tools():
        print(f"quadcbf profile --target {' '.join(args.target)}: {missing_tools()}",
              file=sys.stderr)
        return 2
    from harness.onboard import PER_FAMILY
    from harness.profile import CASES
    unknown = set(args.controller or ()) - {c[0] for c in CASES}
    if unknown:
        raise ValueError(f"unknown controller(s) {', '.join(sorted(unknown))} (have: "
                         f"{', '.join(c[0] for c in CASES)})")
    if args.per_family is not None and args.per_family < 0:
        raise ValueError("--per-family must be ≥ 0")
    cases = [c for c in CASES if not args.controller or c[0] in args.controller]
    profile(args.out, samples=args.samples, repeat=args.repeat, sitl=not args.no_sitl,
            targets=targets, json_path=args.json, cases=cases,
            per_family=PER_FAMILY if args.per_family is None else args.per_family)
    return 0


def cmd_snapshot(args) -> int:
    from harness.snapshot import snapshot
    took = snapshot(args.out, per_family=args.per_family, seed=args.seed, workers=args.workers,
                    samples=args.samples, repeat=args.repeat, sitl=args.sitl,
                    flood_seconds=args.flood_seconds)
    print(f"wrote {args.out} in {sum(took.values()) / 60:.1f} min: "
          + ", ".join(f"{k} {v / 60:.1f}" for k, v in took.items()))
    return 0


def cmd_fly(args) -> int:
    from harness import report, scenario
    from harness.fly import fly
    sc = scenario.load(args.scenario)
    res, run = fly(sc, args.controller, args.out, connect=args.connect,
                   lockstep=not args.realtime, speed=args.speed, overrides=_overrides(args.set),
                   solver=args.solver, sign=args.sign)
    m = run["metrics"]
    clock = "real time" if args.realtime else "lockstep"
    print(f"{sc.name} / {args.controller} over MAVLink ({clock}): MAE {m['mae']:.4f} m  "
          f"MSE {m['mse']:.4f} m²  MSM {m['msm']:.4f} m  OS {m['os']:.4f} m  "
          f"collisions {run['collisions']}")
    d, c = m["decision_time_s"], run["sitl"]["call_time_s"]
    print(f"onboard control step [µs]: median {d['median'] * 1e6:.2f}  p99 "
          f"{d['p99'] * 1e6:.2f}  max {d['max'] * 1e6:.2f}; of it the generated call: median "
          f"{c['median'] * 1e6:.2f}  p99 {c['p99'] * 1e6:.2f}; deadline misses "
          f"{run['sitl']['deadline_misses']}")
    stem = Path(args.out) / f"{sc.name}_{args.controller}_sitl"
    print(f"wrote {stem}.json, {stem}.csv and {stem}.tlog")
    if args.json:
        report.write_json(run, args.json)
    return 0


def cmd_check_clients(args) -> int:
    import json
    from harness.clients import check_mavproxy, check_mavsdk
    checks = {"mavsdk": check_mavsdk,
              "mavproxy": lambda: check_mavproxy(Path(args.out) / "mavproxy")}
    unknown = set(args.clients) - set(checks)
    if unknown:
        raise ValueError(f"unknown client(s) {', '.join(sorted(unknown))} (have: mavsdk, mavproxy)")
    for name in args.clients or list(checks):
        print(f"{name}: {json.dumps(checks[name](), default=str)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["sitl"]:  # the vehicle's own parser takes every option after it
        from firmware_sim.cli import main as sitl_main
        return sitl_main(argv[1:])
    ap = argparse.ArgumentParser(prog="quadcbf", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    g = sub.add_parser("generate", help="write the CasADi-generated C into generated/")
    g.add_argument("--out", type=Path, default=GENERATED,
                   help="the folder to write (default: the installed generated package)")
    g.add_argument("--check", action="store_true", help="only compare with a fresh generation")
    g.set_defaults(fn=cmd_generate)

    s = sub.add_parser("simulate", help="fly one scenario with one controller")
    s.add_argument("--scenario", required=True, help="TOML file, or a shipped scenario's name")
    s.add_argument("--controller", required=True, choices=CONTROLLERS)
    s.add_argument("--solver", choices=MPC_SOLVERS,
                   help="MPC solver: converged SQP (default), real-time iteration, IPOPT "
                        "as generated C, IPOPT from Python")
    s.add_argument("--prediction", choices=PREDICTIONS,
                   help="MPC prediction model: euler (eq. 20, default) or rk4")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a runtime controller parameter (repeatable)")
    s.add_argument("--out", default="results", help="folder for the CSV record and figure")
    s.add_argument("--json", type=Path, help="write the run's metrics as JSON here")
    s.add_argument("--check-integration", action="store_true",
                   help="replay the run's commands with the plant substep halved and "
                        "report the largest position change")
    s.set_defaults(fn=cmd_simulate)

    from harness.campaign import CONTROLLERS as CAMPAIGN_CONTROLLERS, FAMILIES
    cp = sub.add_parser("campaign", help="seeded Monte Carlo safety campaign over fair "
                                         "random scenarios (local pool or Dask)")
    cp.add_argument("--out", type=Path, default=Path("campaign"),
                    help="folder for scenarios/, runs.csv, summary.json/.md and figures; "
                         "a re-run into it resumes")
    cp.add_argument("--per-family", type=int, default=20, help="scenarios per family")
    cp.add_argument("--families", default=",".join(FAMILIES),
                    help=f"comma-separated, of {', '.join(FAMILIES)}")
    cp.add_argument("--controllers", default=",".join(CAMPAIGN_CONTROLLERS),
                    help="comma-separated NAME[:SOLVER[:PREDICTION]], e.g. mpc-cbf:rti")
    cp.add_argument("--seed", type=int, default=0)
    cp.add_argument("--scenarios", type=Path,
                    help="fly this folder's *.toml instead of generated scenarios")
    cp.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="local worker processes (default: one per core)")
    cp.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="run on this Dask distributed scheduler instead")
    cp.add_argument("--no-progress", action="store_true", help="no progress bar")
    cp.set_defaults(fn=cmd_campaign)

    r = sub.add_parser("reproduce", help="Tables I–II and Figs. 1–9 beside the paper's values")
    r.add_argument("--out", type=Path, default=Path("results"))
    r.add_argument("--strict", action="store_true", help="exit 1 if a paper claim is not held")
    r.set_defaults(fn=cmd_reproduce)

    b = sub.add_parser("profile", help="decision times against Table II: C loop, cffi, "
                                       "onboard SITL, peers; on emulated flight-controller "
                                       "cores")
    b.add_argument("--samples", type=int, default=2000,
                   help="recorded closed-form inputs to time (MPCs: every step)")
    b.add_argument("--repeat", type=int, default=200, help="calls per sample in the C loop")
    b.add_argument("--no-sitl", action="store_true",
                   help="skip the onboard timings (real-time SITL flights, ~3 min)")
    from harness.embedded import TARGETS as EMULATED
    b.add_argument("--target", action="append", choices=("host", *EMULATED),
                   help="where to run (repeatable; default: all, the emulated cores where "
                        "their toolchain is installed): host timings, or the generated "
                        "controllers built for and run on a QEMU Cortex-M7 (all) or "
                        "Cortex-M4F (closed form)")
    b.add_argument("--controller", action="append", metavar="KEY",
                   help="profile only this controller: cbf-eb/2d, cbf-cb/2d, cbf-eb/3d, "
                        "mpc-dc/rti, … (repeatable; default: all)")
    b.add_argument("--per-family", type=int,
                   help="campaign scenarios per family whose flights the closed forms' "
                        "onboard step replays on the Cortex-M7, beside the worst cases "
                        "(default: harness.onboard.PER_FAMILY)")
    b.add_argument("--out", type=Path, default=Path("results"),
                   help="folder for profile.md, profile_cdf.png and the SITL records")
    b.add_argument("--json", type=Path)
    b.set_defaults(fn=cmd_profile)

    sn = sub.add_parser(
        "snapshot", help="the docs' results: reproduce, a short profile, a small campaign "
                         "and the two benchmarks into docs/results/ (about 7-10 min on "
                         "2 shared cores)",
        description="Runs quadcbf reproduce, quadcbf profile (short, no SITL flights unless "
                    "--sitl), a small seeded quadcbf campaign, quadcbf bench-flood and "
                    "python -m harness.bench_campaign, each writing into --out, with an "
                    "index (README.md) of what ran, on which code and machine. The folder "
                    "is replaced only once every part has finished. Runtime: about 7-10 "
                    "minutes on a loaded 2-core machine (the profile 4, reproduce 1-2, the "
                    "rest about a minute; --sitl adds about 3), plus the first build of the "
                    "generated C (a few minutes) and of the Cortex-M images. Run it from "
                    "the checkout's root.")
    sn.add_argument("--out", type=Path, default=Path("docs/results"),
                    help="the folder to write (default docs/results); an existing one must "
                         "be an earlier snapshot")
    sn.add_argument("--per-family", type=int, default=2, help="campaign scenarios per family")
    sn.add_argument("--seed", type=int, default=0, help="campaign seed")
    sn.add_argument("--workers", type=int, default=2, help="campaign worker processes")
    sn.add_argument("--samples", type=int, default=200,
                    help="profile: recorded closed-form inputs to time")
    sn.add_argument("--repeat", type=int, default=20, help="profile: calls per sample")
    sn.add_argument("--sitl", action="store_true",
                    help="profile: also the onboard timings (real-time SITL flights)")
    sn.add_argument("--flood-seconds", type=float, default=2.0,
                    help="bench-flood: length of each run")
    sn.set_defaults(fn=cmd_snapshot)

    sub.add_parser("sitl", help="start a MAVLink SITL vehicle (options: quadcbf sitl -h)")

    f = sub.add_parser("fly", help="fly a scenario through the SITL vehicle over MAVLink")
    f.add_argument("--scenario", required=True, help="TOML file, or a shipped scenario's name")
    f.add_argument("--controller", required=True, choices=CONTROLLERS)
    f.add_argument("--solver", choices=("sqp", "rti", "ipopt-c"), help="MPC solver onboard")
    f.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a runtime controller parameter (repeatable)")
    f.add_argument("--connect", metavar="udpin:HOST:PORT",
                   help="use a running vehicle (sending to HOST:PORT) instead of spawning one")
    f.add_argument("--realtime", action="store_true",
                   help="real-time vehicle (default: lockstep, deterministic)")
    f.add_argument("--speed", type=float, default=1.0, help="real-time speed factor")
    f.add_argument("--sign", metavar="PASSPHRASE", help="MAVLink 2 signing on the link")
    f.add_argument("--out", default="results", help="folder for .tlog, CSV and JSON records")
    f.add_argument("--json", type=Path, help="also write the metrics JSON here")
    f.set_defaults(fn=cmd_fly)

    c = sub.add_parser("check-clients",
                       help="drive a SITL vehicle with MAVSDK and MAVProxy, unmodified")
    c.add_argument("clients", nargs="*", metavar="CLIENT",
                   help="mavsdk and/or mavproxy (default: both)")
    c.add_argument("--out", default="results", help="MAVProxy's state folder goes here")
    c.set_defaults(fn=cmd_check_clients)

    n = sub.add_parser("bench-flood", help="command latency, telemetry gaps and deadline "
                                          "misses of a real-time vehicle under a UDP flood")
    n.add_argument("--seconds", type=float, default=5.0, help="length of each run")
    n.add_argument("--rate", type=float, default=20_000, help="flood datagrams per second")
    n.add_argument("--controller", choices=CONTROLLERS, default="cbf-eb")
    n.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="run the vehicle SCHED_FIFO at priority N (quadcbf sitl --rt-priority)")
    n.set_defaults(fn=cmd_bench_flood)

    args = ap.parse_args(argv)
    from harness.campaign import CampaignError
    from harness.clients import ClientCheckError
    from harness.controllers import NonFiniteInputError
    from harness.generated import GeneratedCodeError
    from harness.scenario import ScenarioError
    from harness.ground import GroundError
    from harness.simulate import SimulationError
    try:
        return args.fn(args)
    except KeyboardInterrupt:
        print(f"quadcbf {args.command}: interrupted", file=sys.stderr)
        return 130
    except (CampaignError, ScenarioError, SimulationError, NonFiniteInputError, GeneratedCodeError,
            GroundError, ClientCheckError, ValueError, OSError) as e:  # OSError: a bad path
        print(f"quadcbf {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
