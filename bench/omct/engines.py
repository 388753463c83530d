"""The OMCT engines: three ways to answer one test point, with one result format.

* ``linear``: the linearised CWA path from input to output as python-control transfer
  functions of the motion set (the "filter prediction"), tilt-coordination paths included;
* ``cwa``: the nonlinear time-domain CWA (rate limiter, L_IS/T_S, exact tilt) driven by each
  test sinusoid, analysed by the first-harmonic Fourier ratio over whole periods after the
  start-up transient (Stroosma et al. 2013), with the harmonic distortion;
* ``mujoco`` (``bench.omct.mujoco_engine``): the same CWA demand driven through the MuJoCo
  bench, measured at the pilot site.

Gains and phases are normalised so that a perfect simulator scores gain 1 and phase 0 on the
main tests; each test's unit is stated in its definition (``bench/data/omct_tests.toml``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import control as ct
import numpy as np

import cwa
from bench.omct.definition import (
    ROT_AXES,
    TRANS_AXES,
    OmctDefinition,
    OmctTest,
    TestSignal,
    output_signal,
    test_signal,
)
from cwa.filters import hp_tf, lp_tf
from cwa.motion_set import MotionSet


# --- linear engine ------------------------------------------------------------------------
def linear_tf(ms: MotionSet, test: OmctTest) -> ct.TransferFunction:
    """The linearised CWA from the test's input to its output (small angles).

    With H_r the rotational high-pass of the input axis and H_HP/H_LP the translational
    high-pass and tilt low-pass of the coupled axis:
    attitude of the simulator per aircraft attitude  H_att = H_r (+ H_LP if gravity);
    specific force of the simulator per gravity cue / per input force
    H_f = H_HP (u - H_att) + H_att  with u = 1 with gravity, 0 without (pitch/roll inputs),
    and H_HP (1 - H_LP) + H_LP for surge/sway inputs (the tilt feeds back through L_IS).
    """
    one = ct.tf([1], [1])
    i = test.input
    if test.rotational_input:
        r = ROT_AXES[i]
        H_r = hp_tf(ms.hp[3 + r])
        if i == "yaw":
            return H_r
        H_hp = hp_tf(ms.hp[1 - r])  # pitch couples into surge (x), roll into sway (y)
        H_lp = lp_tf(ms.lp[1 - r])
        H_att = H_r + H_lp if test.gravity else H_r
        if test.output == i:
            return H_att
        return H_hp * ((one if test.gravity else 0 * one) - H_att) + H_att
    a = TRANS_AXES[i]
    H_hp = hp_tf(ms.hp[a])
    if i == "heave":
        return H_hp
    H_lp = lp_tf(ms.lp[a])
    if test.output == i:
        return H_hp * (one - H_lp) + H_lp
    return H_lp  # surge -> pitch, sway -> roll: the tilt expressed as its gravity cue


def linear_engine(ms: MotionSet, tests: Sequence[OmctTest], omegas: np.ndarray
                  ) -> dict[int, np.ndarray]:
    """Complex response per test at each frequency."""
    out = {}
    for t in tests:
        resp = ct.frequency_response(linear_tf(ms, t), omegas)
        out[t.id] = np.asarray(resp.complex).reshape(-1)
    return out


def sinacori_points(ms: MotionSet, omega: float = 1.0) -> dict[str, dict[str, float]]:
    """Gain and phase distortion [deg] of each axis' motion filter at 1 rad/s
    (Sinacori/Schroeder, thesis sec. 2.4.1 and Fig. 4.18)."""
    names = ("surge", "sway", "heave", "roll", "pitch", "yaw")
    out = {}
    for name, h in zip(names, ms.hp, strict=True):
        H = complex(hp_tf(h)(1j * omega))
        out[name] = {"gain": abs(H), "phase_deg": math.degrees(math.atan2(H.imag, H.real))}
    return out


@dataclass(frozen=True)
class Harmonic:
    H: complex  # output first harmonic / reference first harmonic
    distortion: float  # RMS of what is not mean or first harmonic, / RMS of the first harmonic


def first_harmonic_ratio(t, y, ref, omega, t0, periods) -> Harmonic:
    """First-harmonic ratio of output to reference over whole periods from t0.

    The Fourier coefficients at omega are taken by a least-squares fit of mean + cos + sin
    over the window (Stroosma et al. 2013 use the DFT over whole periods; on a sampled grid
    whose step does not divide the period the plain DFT sum leaks O(dt/T), the fit does not).
    """
    T = 2 * math.pi / omega
    m = (t >= t0 - 1e-9) & (t <= t0 + periods * T + 1e-9)
    tt, yy, rr = t[m], y[m], ref[m]
    X = np.column_stack([np.ones_like(tt), np.cos(omega * tt), np.sin(omega * tt)])
    cy, *_ = np.linalg.lstsq(X, yy, rcond=None)
    cr, *_ = np.linalg.lstsq(X, rr, rcond=None)
    Y = complex(cy[1], -cy[2])  # y ~ Re(Y exp(j w t))
    R = complex(cr[1], -cr[2])
    resid = yy - X @ cy
    fh_rms = abs(Y) / math.sqrt(2)
    dist = float(np.sqrt(np.mean(resid**2)) / fh_rms) if fh_rms > 0 else float("inf")
    return Harmonic(Y / R, dist)


@dataclass(frozen=True)
class PointResult:
    H: complex
    distortion: float
    tilt_limited_fraction: float
    extra: dict = field(default_factory=dict)  # engine-specific numbers (leg usage, ...)

    def as_dict(self) -> dict:
        return {"gain": abs(self.H), "phase_deg": math.degrees(np.angle(self.H)),
                "distortion": self.distortion,
                "tilt_limited_fraction": self.tilt_limited_fraction, **self.extra}


def cwa_batch(ms: MotionSet, defn: OmctDefinition, tests, k: int, dt: float):
    """The test signals of frequency index k and the CWA run of all of them (one batch)."""
    sigs = [test_signal(defn, t, k, dt) for t in tests]
    F = np.stack([s.f_AA for s in sigs])
    W = np.stack([s.omega_AA for s in sigs])
    return sigs, cwa.run(F, W, dt, ms)


def analysis_mask(s: TestSignal) -> np.ndarray:
    T = 2 * math.pi / s.omega
    return (s.t >= s.t0) & (s.t < s.t0 + s.periods * T)


def _cwa_group(ms: MotionSet, defn: OmctDefinition, tests, k: int, dt: float, keep: bool):
    sigs, res = cwa_batch(ms, defn, tests, k, dt)
    out = []
    for i, s in enumerate(sigs):
        y = output_signal(s.test, res.f_SS[i], res.omega_SS[i], res.beta_S[i])
        h = first_harmonic_ratio(s.t, y, s.reference, s.omega, s.t0, s.periods)
        lim = float(np.mean(res.tilt_limited[i][analysis_mask(s)]))
        series = None
        if keep:
            series = {"t": s.t, "input": s.reference, "cwa": y, "pose": res.pose[i]}
        out.append((s, PointResult(h.H, h.distortion, lim), series))
    return out


def cwa_engine(ms: MotionSet, tests: Sequence[OmctTest], defn: OmctDefinition,
               dt: float = 0.01, workers: int | None = None, keep_series: bool = False,
               progress=None):
    """Time-domain CWA at every test point; the tests of one frequency run as one batch and
    the frequencies run on ``workers`` threads (the compiled kernel releases the GIL).
    ``progress(points done, points total, label)`` after each frequency."""
    workers = workers or os.cpu_count() or 1
    ks = range(len(defn.omegas))
    groups = []
    with ThreadPoolExecutor(max_workers=workers) as ex:
        for k, grp in zip(ks, ex.map(lambda k: _cwa_group(ms, defn, tests, k, dt, keep_series),
                                     ks), strict=True):
            groups.append(grp)
            if progress:
                progress((k + 1) * len(tests), len(ks) * len(tests),
                         f"cwa, {defn.omegas[k]:.3g} rad/s")
    results: dict[int, list[PointResult]] = {t.id: [None] * len(ks) for t in tests}
    series: dict[tuple[int, int], dict] = {}
    for k, grp in zip(ks, groups, strict=True):
        for s, pr, ser in grp:
            results[s.test.id][k] = pr
            if ser is not None:
                series[(s.test.id, k)] = ser
    return results, series
