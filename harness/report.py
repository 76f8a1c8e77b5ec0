"""Run records (CSV, JSON) and figures, all made from SimResult objects."""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness import metrics  # noqa: E402


def run_json(res) -> dict:
    """The JSON object of one run (`quadcbf simulate --json`)."""
    return {
        "scenario": res.scenario.name,
        "controller": res.controller,
        "solver": res.solver,
        "params": res.params,
        "plant_substep_s": res.plant_substep_s,
        "metrics": metrics.summary(res),
        "collisions": metrics.collisions(res),
    }


def write_json(obj, path: Path) -> None:
    def clean(o):
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if isinstance(o, float) and not math.isfinite(o):
            return None  # JSON has no Inf/NaN; null means "not defined" (e.g. no obstacles)
        return o
    Path(path).write_text(json.dumps(clean(obj), indent=2, sort_keys=True) + "\n")


def write_csv(res, path: Path) -> None:
    """One row per physics period: time, state, reference, the control step's input and
    diagnostics (held between control steps), tracking error and clearance."""
    held = res.control_index
    cols, names = [res.t[:, None], res.state, res.ref, res.u[held]], ["t"]
    names += list(res.state_fields)
    names += [f"ref_{i}" for i in range(res.ref.shape[1])]
    names += [f"u_{i}" for i in range(res.u.shape[1])]
    for k, v in res.info.items():
        v = v.reshape(len(res.u), -1)[held]
        cols.append(v)
        names += [k] if v.shape[1] == 1 else [f"{k}_{i}" for i in range(v.shape[1])]
    c = metrics.clearance(res)
    cols += [res.decision_s[held][:, None], metrics.tracking_error(res)[:, None],
             (c.min(axis=1) if c.size else np.full(len(res.t), np.nan))[:, None]]
    names += ["decision_s", "tracking_error_m", "min_clearance_m"]
    np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(names), comments="",
               fmt="%.10g")


def _altitude(z):
    return -z  # NED z down; figures show altitude


def plot_trajectories(results, path: Path, title: str) -> None:
    """Planar x–altitude paths (or a 3D view) of several runs against the reference."""
    first = results[0]
    dim = first.scenario.dim
    fig = plt.figure(figsize=(9, 4.5 if dim == 2 else 6.5))
    ax = fig.add_subplot(projection="3d" if dim == 3 else None)
    ref = first.ref[:, :dim]
    if dim == 2:
        ax.plot(ref[:, 0], _altitude(ref[:, 1]), "k--", lw=1, label="desired")
        for r in results:
            ax.plot(r.position[:, 0], _altitude(r.position[:, 1]), label=r.controller)
        for j, o in enumerate(first.scenario.obstacles):
            track = first.obstacles[:, j]
            moving = np.ptp(track, axis=0).max() > 1e-9
            if moving:
                ax.plot(track[:, 0], _altitude(track[:, 1]), ":", color="gray", lw=1)
            ax.add_patch(plt.Circle((o.position_m[0], _altitude(o.position_m[1])),
                                    max(o.radius_m, 0.05), color="tab:red", alpha=0.6))
        ax.set_xlabel("x (north) [m]")
        ax.set_ylabel("altitude [m]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.plot(ref[:, 0], ref[:, 1], _altitude(ref[:, 2]), "k--", lw=1, label="desired")
        for r in results:
            p = r.position
            ax.plot(p[:, 0], p[:, 1], _altitude(p[:, 2]), label=r.controller)
        obs = first.obstacles[0]
        ax.scatter(obs[:, 0], obs[:, 1], _altitude(obs[:, 2]), color="tab:red", s=40,
                   label="obstacles")
        ax.set_xlabel("x (north) [m]")
        ax.set_ylabel("y (east) [m]")
        ax.set_zlabel("altitude [m]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_clearance(results, path: Path, title: str, threshold: float | None = None) -> None:
    """Minimum clearance to any obstacle (centre distance − radius) over time."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for r in results:
        ax.plot(r.t, metrics.clearance(r).min(axis=1), label=r.controller)
    if threshold is not None:
        ax.axhline(threshold, color="tab:red", ls="--", lw=1, label=f"threshold {threshold}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("min clearance [m]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_run(res, path: Path) -> None:
    """The figure of one `quadcbf simulate` run: path on top, clearance below."""
    stem = Path(path)
    plot_trajectories([res], stem, f"{res.scenario.name} — {res.controller}")
    if res.scenario.obstacles:
        plot_clearance([res], stem.with_name(stem.stem + "_clearance.png"),
                       f"{res.scenario.name} — {res.controller}")
