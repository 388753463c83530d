"""The motion envelope of a run (thesis Fig. 4.20): the used fraction of each Table 2.5 limit
per DoF and of each leg's stroke, and the count of limit events.

Leg usage is measured from the neutral leg length: 0 at neutral, 1.0 at either end of the
stroke, ``max((L - L_n)/(L_max - L_n), (L_n - L)/(L_n - L_min))``.

Two accelerations per DoF: ``acceleration`` is the CWA's own (analytic S_I'', central
difference of beta_S', as the thesis predicts the envelope), ``acceleration_command`` the
peak of the not-a-knot cubic spline through the CWA's pose samples (``cwa.spline``), which
is the command the bench executes after resampling to 1 ms and what the tuner checks. They
differ at the release of the tilt-rate limiter (a step in tilt rate), by 2-3x in roll.
"""

from __future__ import annotations

import numpy as np

from cwa.limits import DOFS, aves_limits, envelope_fractions
from cwa.spline import peak_acceleration

from .geometry import Geometry

KINDS = ("excursion", "velocity", "acceleration")


def leg_usage(L: np.ndarray, geom: Geometry) -> np.ndarray:
    """(..., 6) usage of each leg's stroke from neutral at every sample (>1: beyond)."""
    Ln = geom.neutral_leg_lengths()
    L = np.asarray(L, float)
    return np.maximum((L - Ln) / (geom.leg_max_m - Ln), (Ln - L) / (Ln - geom.leg_min_m))


def rising_edges(flag: np.ndarray) -> int:
    """Number of separate intervals on which a (N,) boolean is true."""
    f = np.asarray(flag, bool).astype(np.int8)
    return int(f[0] + np.count_nonzero(np.diff(f) == 1)) if f.size else 0


def dof_usage_series(pose, pose_dot, pose_ddot) -> np.ndarray:
    """(N,) the largest used fraction of any Table 2.5 limit at each sample."""
    pos = np.asarray(pose)
    fr = envelope_fractions(pos, pos, np.abs(pose_dot), np.abs(pose_ddot))
    return np.max(np.concatenate([fr[k] for k in KINDS], axis=-1), axis=-1)


def command_acceleration_fraction(pose: np.ndarray, dt: float) -> np.ndarray:
    """(..., 6) used fraction of each Table 2.5 acceleration limit by the cubic-spline
    command through ``pose`` (..., N, 6) sampled every ``dt`` s."""
    acc = peak_acceleration(np.swapaxes(np.asarray(pose, float), -1, -2), dt)
    return acc / aves_limits().acceleration


def run_envelope(cwa_res, bench_run, geom: Geometry) -> dict:
    """Envelope and limit events of one bench run (commanded DoF, measured legs, forces)."""
    fr = cwa_res.envelope.fractions()
    fr["acceleration_command"] = command_acceleration_fraction(
        cwa_res.pose, float(cwa_res.t[1] - cwa_res.t[0]) if len(cwa_res.t) > 1 else 1.0)[None]
    dof = {d: {k: float(fr[k][0, i]) for k in (*KINDS, "acceleration_command")}
           for i, d in enumerate(DOFS)}
    u_cmd = leg_usage(bench_run.leg_cmd, geom)
    u_meas = leg_usage(bench_run.leg_meas, geom)
    v_use = np.abs(bench_run.leg_vel) / geom.leg_velocity_max_m_s
    legs = {f"leg_{i + 1}": {"stroke_usage_cmd": float(u_cmd[:, i].max()),
                             "stroke_usage_meas": float(u_meas[:, i].max()),
                             "velocity_usage": float(v_use[:, i].max())} for i in range(6)}
    dof_series = dof_usage_series(cwa_res.pose, np.concatenate(
        [cwa_res.S_I_dot, cwa_res.beta_S_dot], -1), np.concatenate(
        [cwa_res.S_I_ddot, cwa_res.beta_S_ddot], -1))
    events = {"dof_limit": rising_edges(dof_series > 1.0),
              "leg_stroke": rising_edges(np.any(u_meas > 1.0, axis=-1)),
              "leg_velocity": rising_edges(np.any(v_use > 1.0, axis=-1)),
              "actuator_force": rising_edges(np.any(bench_run.force_saturated, axis=-1))}
    max_frac = max(max(v.values()) for v in dof.values())
    return {"dof": dof, "legs": legs, "max_dof_fraction": float(max_frac),
            "max_leg_usage": float(u_meas.max()), "max_leg_usage_cmd": float(u_cmd.max()),
            "limit_events_by_kind": events, "limit_events": int(sum(events.values())),
            "definition": "fraction of each Table 2.5 limit (commanded; acceleration = the "
                          "CWA's own, acceleration_command = the cubic-spline command the "
                          "bench executes) and of each leg's stroke from neutral (1.0 = end "
                          "of stroke); events = separate intervals beyond a limit"}


# --- predicted envelope over several records (thesis Fig. 4.20) ---------------------------


def predicted_envelope(fd, ms, geom: Geometry) -> dict[str, np.ndarray]:
    """Used fractions of one record through the CWA (no physics), as the thesis predicts them:
    ``excursion``/``velocity``/``acceleration`` (6,) per DoF and ``leg_stroke`` (6,) per leg
    (IK of the commanded poses, usage from neutral)."""
    import cwa

    from .kinematics import leg_lengths

    res = cwa.run(fd.f_AA, fd.omega_AA, fd.dt, ms)
    fr = res.envelope.fractions()
    L = leg_lengths(res.S_I, res.beta_S, geom, check=False)
    out = {k: fr[k][0] for k in KINDS}
    out["acceleration_command"] = command_acceleration_fraction(res.pose, fd.dt)
    out["leg_stroke"] = leg_usage(L, geom).max(axis=0)
    return out


def spread(envs: list[dict[str, np.ndarray]]) -> dict[str, dict[str, np.ndarray]]:
    """min / mean / max over records of every fraction."""
    return {k: {s: getattr(np, s)(np.stack([e[k] for e in envs]), axis=0)
                for s in ("min", "mean", "max")} for k in envs[0]}


def envelope_figure(per_set: dict[str, dict], path, margin: float | None = 0.6) -> None:
    """Horizontal spans (min..max over records) with the mean marked, one panel per kind of
    limit, one row per DoF or leg, one colour per motion set — in the style of Fig. 4.20."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("excursion", DOFS), ("velocity", DOFS), ("acceleration", DOFS),
              ("acceleration_command", DOFS),
              ("leg_stroke", tuple(f"leg {i + 1}" for i in range(6)))]
    fig, axes = plt.subplots(1, len(panels), figsize=(16, 3.8), sharex=True)
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    n = len(per_set)
    for ax, (kind, labels) in zip(axes, panels, strict=True):
        for si, (name, sp) in enumerate(per_set.items()):
            y = np.arange(6) + (si - (n - 1) / 2) * 0.8 / max(n, 1)
            lo, mean, hi = (100 * sp[kind][s] for s in ("min", "mean", "max"))
            ax.hlines(y, lo, hi, color=colors[si % len(colors)], lw=3, alpha=0.6)
            ax.plot(mean, y, "o", color=colors[si % len(colors)], ms=4,
                    label=name if kind == "excursion" else None)
        if margin is not None:
            ax.axvline(100 * margin, color="0.4", ls="--", lw=1)
        ax.axvline(100, color="k", lw=1)
        ax.set_yticks(np.arange(6), labels)
        ax.invert_yaxis()
        ax.set_title(kind.replace("_", " "))
        ax.set_xlabel("used fraction of the limit [%]")
        ax.grid(True, axis="x", alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Predicted motion envelope: span over the records, mean marked "
                 "(dashed: 60 % safety margin, Table 4.5)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
