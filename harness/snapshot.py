"""`quadcbf snapshot`: the measured numbers the docs link to, written by the existing
commands into one folder (docs/results/ by default), with an index of what ran where.

A thin wrapper: `quadcbf reproduce`, a short `quadcbf profile` (no SITL flights unless
asked), a small seeded `quadcbf campaign`, a short `quadcbf bench-flood` and
`python -m harness.bench_campaign`, each as that command runs it, their printout kept
beside their files. It writes into a fresh folder next to `out` and swaps it in only when
every part has finished, so an interrupted snapshot leaves the previous one in place.
"""

from __future__ import annotations

import contextlib
import os
import platform
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

INDEX = "README.md"
MARKER = "Written by `quadcbf snapshot`"  # the index's first line names its writer


class _Tee:
    """Writes to a file and to the terminal: a benchmark's printout is its result."""

    def __init__(self, path: Path):
        self.file, self.term = open(path, "w"), sys.stdout

    def write(self, s: str) -> int:
        self.file.write(s)
        return self.term.write(s)

    def flush(self) -> None:
        self.file.flush()
        self.term.flush()


def _printout(path: Path, fn, *args, **kwargs):
    tee = _Tee(path)
    try:
        with contextlib.redirect_stdout(tee):
            return fn(*args, **kwargs)
    finally:
        tee.file.close()


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, timeout=30,
                              cwd=Path(__file__).resolve().parents[1]).stdout.strip()
    except OSError:
        return ""


def snapshot(out: Path, *, per_family: int = 2, seed: int = 0, workers: int = 2,
             samples: int = 200, repeat: int = 20, sitl: bool = False,
             flood_seconds: float = 2.0) -> dict[str, float]:
    """Every part into `out` (replaced as a whole at the end); the wall time of each."""
    from harness.bench_campaign import main as bench_campaign
    from harness.campaign import campaign
    from harness.flood import bench_flood
    from harness.profile import profile
    from harness.reproduce import reproduce
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (
            (out / INDEX).exists() and (out / INDEX).read_text().startswith(MARKER)):
        raise ValueError(f"{out} is not empty and not a snapshot: give another --out")
    new = out.with_name(out.name + ".new")
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
    started = datetime.now(timezone.utc)
    load = os.getloadavg()[0]
    parts = {
        "reproduce": lambda: reproduce(new),
        "profile": lambda: profile(new, samples=samples, repeat=repeat, sitl=sitl),
        "campaign": lambda: campaign(new / "campaign", per_family=per_family, seed=seed,
                                     workers=workers, progress=False),
        "bench-flood": lambda: _printout(new / "bench-flood.txt", bench_flood,
                                         flood_seconds, 20_000, "cbf-eb"),
        "bench-campaign": lambda: _printout(new / "bench-campaign.txt", bench_campaign,
                                            ["--no-dask", "--runs", "2", "--repeat", "3"]),
    }
    took = {}
    for name, run in parts.items():
        print(f"quadcbf snapshot: {name}", flush=True)
        t0 = time.perf_counter()
        run()
        took[name] = time.perf_counter() - t0
    commit = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    lines = [
        f"{MARKER} on {started:%Y-%m-%d}; every number the docs cite comes from "
        "here. Re-run it with the same command; numbers of wall time depend on the machine "
        "and its load, counts and metrics do not.", "",
        "```sh",
        f"quadcbf snapshot --out {out} --per-family {per_family} --seed {seed} "
        f"--workers {workers} --samples {samples} --repeat {repeat}"
        + (" --sitl" if sitl else "") + f" --flood-seconds {flood_seconds:g}",
        "```", "",
        f"Code: {commit or 'unknown'}{' with uncommitted changes' if dirty else ''}. "
        f"Machine: Python {platform.python_version()}, {platform.platform()}, "
        f"{os.cpu_count()} cores, load average {load:.2f} at the start.", "",
        "| file | written by | what | wall time |", "|---|---|---|---|",
        f"| [tables.md](tables.md), tables.json, fig*.png | `quadcbf reproduce` | Tables I–II "
        f"and Figs. 1–9 beside the paper's, the paper's claims held or not, every run, the "
        f"plant's integration check, SQP against IPOPT | {took['reproduce'] / 60:.1f} min |",
        f"| [profile.md](profile.md), profile_cdf.png | `quadcbf profile "
        f"--samples {samples} --repeat {repeat}{'' if sitl else ' --no-sitl'}` | decision "
        f"times on this host and, where the toolchain is installed, instruction counts, "
        f"sizes and stack on emulated Cortex-M7/M4F cores | {took['profile'] / 60:.1f} min |",
        f"| [campaign/summary.md](campaign/summary.md), campaign/ | `quadcbf campaign "
        f"--per-family {per_family} --seed {seed} --workers {workers}` | every family and "
        f"default controller on a few seeded scenarios: a smoke test of the campaign, not its "
        f"rates (those need hundreds of scenarios per family) | {took['campaign'] / 60:.1f} "
        f"min |",
        f"| [bench-flood.txt](bench-flood.txt) | `quadcbf bench-flood --seconds "
        f"{flood_seconds:g}` | a real-time SITL vehicle's command latency, telemetry gaps and "
        f"deadline misses, against the timer floor | {took['bench-flood'] / 60:.1f} min |",
        f"| [bench-campaign.txt](bench-campaign.txt) | `python -m harness.bench_campaign "
        f"--no-dask --runs 2 --repeat 3` | a 24 s flight's wall time on the step and fast "
        f"paths, campaign runs per second | {took['bench-campaign'] / 60:.1f} min |", "",
        f"In all {sum(took.values()) / 60:.1f} min.", ""]
    (new / INDEX).write_text("\n".join(lines))
    old = out.with_name(out.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if out.exists():
        out.rename(old)
    new.rename(out)
    shutil.rmtree(old, ignore_errors=True)
    return took
