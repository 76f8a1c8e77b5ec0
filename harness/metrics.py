"""The paper's metrics (defined in docs/deviations.md), pure functions of a SimResult."""

from __future__ import annotations

import numpy as np


def _distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """‖a − b‖₂ over the last axis, broadcast: the floats of np.linalg.norm(a − b, axis=-1)
    (the squares summed in axis order), with numpy's loops over the samples rather than
    over 2–3 axes (faster on a 3D flight's clearances)."""
    d2 = 0.0
    for i in range(a.shape[-1]):
        e = a[..., i] - b[..., i]
        d2 = d2 + e * e
    return np.sqrt(d2)


def tracking_error(res) -> np.ndarray:
    """e(t) = ‖p(t) − p_d(t)‖₂ over position [m]."""
    return _distance(res.position, res.ref[:, :res.scenario.dim])


def clearance(res) -> np.ndarray:
    """(n, n_obs): centre distance minus obstacle radius [m]."""
    d = _distance(res.position[:, None, :], res.obstacles)
    return d - res.scenario.obstacle_radii[None, :]


def collisions(res) -> int:
    """Samples at which the vehicle's centre is closer to an obstacle's centre than the
    obstacle's radius plus the vehicle's radius."""
    if not res.scenario.obstacles:
        return 0
    inside = clearance(res) < res.scenario.vehicle_radius_m
    return int(inside.any(axis=1).sum())


def timing_stats(samples_s: np.ndarray) -> dict[str, float]:
    s = np.asarray(samples_s, dtype=float)
    q = np.percentile(s, [50, 90, 95, 99])
    return {"median": q[0], "p90": q[1], "p95": q[2], "p99": q[3],
            "max": float(s.max()), "mean": float(s.mean())}


def summary(res) -> dict:
    """Every metric of one run: MAE, MSE, MSM, OS, decision and execution time."""
    e = tracking_error(res)
    c = clearance(res)
    out = {
        "mae": float(e.mean()),
        "mse": float(np.mean(e**2)),
        "os": float(e.max()),
        "msm": float(c.min()) if c.size else float("inf"),
        "decision_time_s": {k: float(v) for k, v in timing_stats(res.decision_s).items()},
        "execution_time_s": float(res.execution_s),
    }
    angles = [res.state_fields.index(a) for a in ("phi", "theta") if a in res.state_fields]
    out["max_tilt_deg"] = float(np.degrees(np.abs(res.state[:, angles]).max()))
    if "fallback" in res.info:
        out["fallbacks"] = int(res.info["fallback"].sum())
        codes, counts = np.unique(res.info["status"].astype(int), return_counts=True)
        out["solver_status"] = {res.status_names[str(c)]: int(k) for c, k in zip(codes, counts)}
        out["solver_iterations_mean"] = float(res.info["iterations"].mean())
    if "h1" in res.info:
        h1 = res.info["h1"]
        out["h1_min"] = float(h1.min())
        out["filter_active_fraction"] = float(np.mean(res.info["active"]))
    if "dropped" in res.info:  # active barriers beyond those the closed form keeps
        out["dropped_barrier_steps"] = int((res.info["dropped"] > 0).sum())
    return out
