"""The OMCT's ``mujoco`` engine: each test sinusoid through the CWA and the MuJoCo bench,
measured at the pilot site (specific force by the accelerometer, rate by the gyro, attitude
read back from the platform body).

The tests of one frequency share a time base and run, five at a time, as one
``mujoco.rollout`` batch (``bench.physics.drive.drive_batch``); these units run on one thread per
core, longest first.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from bench.omct.definition import output_signal
from bench.omct.engines import PointResult, analysis_mask, cwa_batch, first_harmonic_ratio


def mujoco_engine(ms, tests, defn, *, dt: float = 0.01, workers: int | None = None,
                  keep_series: bool = False, progress=None, platform=None):
    """``platform``: the bench's motion platform (default: the default platform); bind it with
    ``functools.partial`` to hand the engine to ``run_omct``."""
    from bench.physics.drive import drive_batch
    from bench.platform.definition import resolve
    from bench.safety.usage import leg_usage

    geom = resolve(platform)
    workers = workers or os.cpu_count() or 1
    results = {t.id: [None] * len(defn.omegas) for t in tests}
    series = {}

    def group(unit):
        # a few points of one frequency: one single-threaded rollout batch; the units run on
        # `workers` threads so that one unit's numpy work (IK, spline, read-back) overlaps
        # another's physics (rollout releases the GIL)
        k, sub = unit
        sigs, res = cwa_batch(ms, defn, sub, k, dt)
        runs = drive_batch(sigs[0].t, res.S_I, res.beta_S, geom=geom, nthread=1)
        out = []
        for i, (s, run) in enumerate(zip(sigs, runs, strict=True)):
            n = len(run.t)  # the bench output stops at the last command sample
            y = output_signal(s.test, run.f_meas, run.omega_meas, run.beta_S_meas)
            h = first_harmonic_ratio(run.t, y, s.reference[:n], s.omega, s.t0, s.periods)
            m = analysis_mask(s)[:n]
            lim = float(np.mean(res.tilt_limited[i][:n][m]))
            extra = {"leg_usage": float(leg_usage(run.leg_meas, geom).max()),
                     "max_loop_error [m]": run.max_loop_error}
            ser = {"measured": np.interp(s.t, run.t, y)} if keep_series else None
            out.append((s.test.id, PointResult(h.H, h.distortion, lim, extra), ser))
        return k, out

    # each frequency in halves, longest first (the lowest frequencies), so that the threads
    # finish together (longest-processing-time-first scheduling)
    tests = list(tests)
    half = (len(tests) + 1) // 2
    units = [(k, sub) for k in range(len(defn.omegas))
             for sub in (tests[:half], tests[half:]) if sub]
    units.sort(key=lambda u: -defn.window(u[0])[2] * len(u[1]))
    n_points, done = len(tests) * len(defn.omegas), 0
    with ThreadPoolExecutor(max_workers=workers) as ex:
        for k, out in ex.map(group, units):
            for tid, pr, ser in out:
                results[tid][k] = pr
                if ser is not None:
                    series[(tid, k)] = ser
            done += len(out)
            if progress:  # (test points done, total, label), bench.cli.progress
                progress(done, n_points, f"bench, {defn.omegas[k]:.3g} rad/s, tests "
                                         + ",".join(str(tid) for tid, _, _ in out))
    return results, series


mujoco_engine.note = ("MuJoCo engine: the CWA demand of each test point drives the closed-chain "
                      "Stewart platform (the platform's generated model, 1 ms step); gain and "
                      "phase are of "
                      "the pilot-site accelerometer/gyro (or the platform attitude for the "
                      "tilt tests) against the aircraft input.")
