"""The hexapod's workspace: the single-DoF limits a joint layout reaches
(``hexbench platform limits``, ``hexbench platform fit``).

Excursions: leg-length limits only (no joint-angle limits), as the geometry fit to thesis
Table 2.5 uses them. Velocities and accelerations: what the legs' speed and acceleration
limits allow along each DoF at neutral (first order: the leg-length Jacobian; at rest the
velocity-product terms vanish).
"""

from __future__ import annotations

import math

import numpy as np

from bench.physics.geometry import Geometry
from bench.physics.kinematics import jacobian, leg_lengths
from cwa.limits import DOFS, DofLimits

# Search range of the single-DoF scan: well beyond any hexapod of this size.
_SCAN_MAX = np.array([4.0, 4.0, 3.0, math.radians(80), math.radians(80), math.radians(80)])
_SCAN_N = 400


def single_dof_limits(geom: Geometry, n_bisect: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Largest single-DoF excursion from neutral in each direction within the leg limits.

    Returns ``(pos, neg)``, each shape (6,) in DOFS order (surge, sway, heave [m], roll,
    pitch, yaw [rad]), both positive magnitudes: the pose ``+pos[i]`` (``-neg[i]``) along DoF
    i is the last one reachable with every leg in ``[leg_min_m, leg_max_m]``. The ray is
    scanned on a fine grid for the first infeasible point (so a non-convex reach does not
    fool the bisection), then bisected between it and the last feasible grid point.
    """
    lo_lim, hi_lim = geom.leg_min_m, geom.leg_max_m

    def feasible(amount: np.ndarray, dof: np.ndarray) -> np.ndarray:
        pose = np.zeros(amount.shape + (6,))
        np.put_along_axis(pose, dof[..., None], amount[..., None], axis=-1)
        L = leg_lengths(pose[..., :3].reshape(-1, 3), pose[..., 3:].reshape(-1, 3), geom,
                        check=False).reshape(amount.shape + (6,))
        return np.all((L >= lo_lim) & (L <= hi_lim), axis=-1)

    dof = np.tile(np.arange(6), 2)  # 12 rays: 6 positive, 6 negative
    sign = np.repeat([1.0, -1.0], 6)
    s = np.linspace(0, 1, _SCAN_N + 1)[1:]
    grid = sign[:, None] * _SCAN_MAX[dof][:, None] * s[None, :]  # (12, n)
    ok = feasible(grid, np.broadcast_to(dof[:, None], grid.shape))
    if not feasible(np.zeros(1), np.zeros(1, int))[0]:
        raise ValueError("geometry: the neutral pose itself violates the leg-length limits")
    first_bad = np.where(ok.all(axis=1), _SCAN_N, np.argmin(ok, axis=1))
    lo = np.where(first_bad > 0, np.take_along_axis(
        np.abs(grid), np.maximum(first_bad - 1, 0)[:, None], 1)[:, 0], 0.0)
    hi = np.where(first_bad < _SCAN_N, np.take_along_axis(
        np.abs(grid), np.minimum(first_bad, _SCAN_N - 1)[:, None], 1)[:, 0], _SCAN_MAX[dof])
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        good = feasible(sign * mid, dof)
        lo = np.where(good, mid, lo)
        hi = np.where(good, hi, mid)
    return lo[:6], lo[6:]


def single_dof_rates(geom, leg_velocity_max: float, leg_acceleration_max: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Largest single-DoF velocity and acceleration at neutral, (6,) each in DOFS order
    [m/s, rad/s; m/s^2, rad/s^2], that keep every leg within the given speed and
    acceleration: ``v_max / max_j |dl_j / dx_i|``."""
    J = np.abs(jacobian(np.zeros(3), np.zeros(3), geom)[0])
    lever = J.max(axis=0)
    return leg_velocity_max / lever, leg_acceleration_max / lever


def limits_table(geom, limits: DofLimits | None = None) -> list[dict]:
    """Achieved single-DoF excursions against the given limits (default: the platform's,
    ``bench.platform.definition.resolve(geom)``), one row per DoF and direction, in data
    units (m, deg)."""
    from bench.platform.definition import resolve

    lim = limits if limits is not None else resolve(geom).limits
    pos, neg = single_dof_limits(geom)
    rows = []
    for i, dof in enumerate(DOFS):
        k = 1.0 if i < 3 else 180 / math.pi
        for sgn, ach, tgt in (("+", pos[i], lim.excursion_pos[i]),
                              ("-", neg[i], lim.excursion_neg[i])):
            rows.append({"dof": dof, "direction": sgn, "unit": "m" if i < 3 else "deg",
                         "target": float(tgt * k), "achieved": float(ach * k),
                         "ratio": float(ach / tgt)})
    return rows
