"""The pilot model that flies JSBSim's AH-1S: outer loops on position, velocity, height and
heading that command the AFCS's attitude references and the collective.

Structure (successive loop closure after McRuer; gains and reasons in
``bench/data/flight/flight.toml [pilot]``), per horizontal ship axis::

    a_cmd = w_v (w_x (e + w_i * integral e) + e_dot)     e = target - position
    phi_cmd   = phi_0   + atan(a_y / g) + atan(a_y_ff / g)    (AFCS roll reference)
    theta_cmd = theta_0 - atan(a_x / g)                        (AFCS pitch reference)

and in height ``a_h = w_hd (w_h (e_h + w_hi * integral e_h) + e_h_dot)``, collective =
``c_0 + a_h * collective_per_m_s2``; in heading the AFCS's heading hold is the inner loop and
the pilot integrates the heading error into its reference (``w_psi``). ``w_x``, ``w_v``,
``w_h``, ``w_hd`` are the loop bandwidths [rad/s] (each loop's crossover for a unit-gain inner
loop); ``w_i``, ``w_hi`` the zeros of the PI position loops, far below the crossover.

The compensatory commands pass an effective time delay (the pilot's, ``delay_s``); the
precognitive feed-forward of a planned manoeuvre (``a_y_ff``, taken ``feed_forward_lead_s``
ahead) does not. Attitude commands stay within ``max_tilt_deg`` of trim, the collective in
[0, 1]. Discrete at JSBSim's step ``dt`` (forward-Euler integrators); plain floats, no
allocation per step: this runs once per JSBSim frame.
"""

from __future__ import annotations

import math

from bench.flight.config import PilotGains
from cwa.frames import G0


class Pilot:
    """One pilot, holding its integrators and its delay line. ``trim`` = (phi_0 [rad],
    theta_0 [rad], collective_0) at the start; call :meth:`step` once per JSBSim frame."""

    __slots__ = ("dt", "wx", "wv", "wi", "wh", "whd", "whi", "wpsi", "kc", "tilt", "phi0",
                 "theta0", "c0", "ix", "iy", "ih", "psi_offset", "buf", "k")

    def __init__(self, gains: PilotGains, trim: tuple[float, float, float], dt: float):
        g = gains
        self.dt = dt
        self.wx, self.wv = g.position_bandwidth_rad_s, g.velocity_bandwidth_rad_s
        self.wi = g.position_integral_rad_s
        self.wh, self.whd = g.height_bandwidth_rad_s, g.climb_rate_bandwidth_rad_s
        self.whi = g.height_integral_rad_s
        self.wpsi = g.heading_integral_rad_s
        self.kc = g.collective_per_m_s2
        self.tilt = math.radians(g.max_tilt_deg)
        self.phi0, self.theta0, self.c0 = trim
        self.ix = self.iy = self.ih = self.psi_offset = 0.0
        n = max(1, int(round(g.delay_s / dt)))
        self.buf = [(trim[0], trim[1], trim[2])] * n
        self.k = 0

    def step(self, ex: float, ey: float, evx: float, evy: float, eh: float, evh: float,
             epsi: float, ay_ff: float) -> tuple[float, float, float, float]:
        """Errors target - aircraft in the ship frame: position [m], velocity [m/s], height
        [m], climb rate [m/s], heading [rad]; ``ay_ff`` planned lateral acceleration [m/s^2].
        Returns (phi_cmd, theta_cmd [rad], heading offset [rad], collective)."""
        dt = self.dt
        self.ix += ex * dt
        self.iy += ey * dt
        self.ih += eh * dt
        self.psi_offset += self.wpsi * epsi * dt
        ax = self.wv * (self.wx * (ex + self.wi * self.ix) + evx)
        ay = self.wv * (self.wx * (ey + self.wi * self.iy) + evy)
        ah = self.whd * (self.wh * (eh + self.whi * self.ih) + evh)
        phi = math.atan(ay / G0)
        theta = -math.atan(ax / G0)
        col = self.c0 + ah * self.kc
        # effective time delay: the command leaves the line n frames later
        k = self.k
        out = self.buf[k]
        self.buf[k] = (phi, theta, col)
        self.k = k + 1 if k + 1 < len(self.buf) else 0
        tilt = self.tilt
        phi_cmd = self.phi0 + max(-tilt, min(tilt, out[0] + math.atan(ay_ff / G0)))
        theta_cmd = self.theta0 + max(-tilt, min(tilt, out[1]))
        return phi_cmd, theta_cmd, self.psi_offset, max(0.0, min(1.0, out[2]))


__all__ = ["Pilot"]
