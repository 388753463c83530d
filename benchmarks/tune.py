"""Benchmark of the offline tuning (issue: one GA generation < 2 s on one core, >= 20x the
one-by-one loop; a full TRA/ROT/OP reproduction < 10 min).

1. One GA generation of 500 candidates (Table 4.5) with the envelope check (Table 2.5 limits
   + leg stroke and speed) over a 60 s, 100 Hz record (bench/data/sidestep_demo.csv): the
   batched objective (one compiled CWA pass for the whole population, fitness vectorised)
   plus the GA's selection and breeding, timed.
2. Baseline measured in the same run: the same 500 candidates evaluated one by one, each
   with its own ``cwa.envelope(..., legs=..., spline=True)`` and ``cwa.fitness.fitness``
   call (the spline: the tuner checks the acceleration of the bench's cubic-spline command).
3. The full reproduction: TRA, ROT and OP by the GA (500 chromosomes, at most 100
   generations, convergence window 15) from ST on the three shipped superslide records,
   timed (skip with --quick).

Runs on one core: BLAS and numba threads are pinned to 1 before numpy is imported.

Measured on the 2-core development machine (Dec 2026, idle): one generation 0.72 s with the
spline acceleration of the bench command in the envelope (4.1 M candidate-steps/s, target
< 2 s met); one-by-one loop 1.07 s, a ratio of only 1.4-1.5x (target >= 20x NOT met; with
HEXBENCH_THREADS=2 the batch takes 0.52 s, 2.4x). The reason is structural: the one-by-one
baseline calls the same compiled kernel, whose per-candidate arithmetic (six third-order
filters, the tilt path, L_IS/T_S trigonometry, six leg lengths and the spline solve per
sample) is the cost; batching only removes the per-call overhead (input checks, filter
discretisation, fitness set-up, about 0.6 ms per candidate). 20x would need the batch at
~20 ns per candidate-step against ~290 ns now: SIMD across candidates (4 doubles with AVX2;
numba has no SVML for vector sin/cos/atan) and both cores together give at most ~8x.
Usage: python benchmarks/tune.py [--quick]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("HEXBENCH_THREADS", "1")  # one thread: the one-core figures

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cwa  # noqa: E402
from bench.records.readers import read_flight_data  # noqa: E402
from bench.studies.problem import SYNTHETIC_DATA, make_problem, read_records  # noqa: E402
from bench.studies.tune import THESIS_TABLE_4_8  # noqa: E402
from cwa.fitness import fitness  # noqa: E402
from cwa.limits import envelope_fractions  # noqa: E402
from cwa.tune import Evaluation, GAConfig, ga, optimise  # noqa: E402


def one_generation() -> tuple[float, float]:
    fd = read_flight_data(ROOT / "bench" / "data" / "sidestep_demo.csv")
    print(f"record: {fd.source}, {fd.duration:.1f} s at {fd.rate_hz:.0f} Hz "
          f"({len(fd.t)} samples)")
    recs = read_records([ROOT / "bench" / "data" / "sidestep_demo.csv"])
    prob = make_problem(recs, "ST", "all")
    rng = np.random.default_rng(0)
    codes = np.stack([rng.integers(0, g.levels, 500) for g in prob.genes], axis=1)
    X = np.stack([g.decode(codes[:, j]) for j, g in enumerate(prob.genes)], axis=1)
    prob.evaluate(X[:2])  # compile / warm caches
    # batched: one GA generation = evaluate 500 (timed here, best of 3) + the GA's own work
    # (sort, breed, cache), timed below with the evaluation replaced by recycled values
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        ev = prob.evaluate(X)
        best = min(best, time.perf_counter() - t0)
    t_eval = best
    def ev_sub(Xb):
        # breeding-only timing: pretend evaluation (values from the real one, recycled)
        k = len(Xb)
        idx = np.arange(k) % 500
        return Evaluation(F=ev.F[idx], F_raw=ev.F_raw[idx], max_fraction=ev.max_fraction[idx],
                          feasible=ev.feasible[idx], fractions={}, safety_factor=ev.F[idx],
                          var_factor=ev.F[idx])

    t0 = time.perf_counter()
    ga(ev_sub, prob.genes, 0, GAConfig(max_generations=2))
    t_breed = (time.perf_counter() - t0) / 2
    t_gen = t_eval + t_breed
    print(f"batched objective, 500 candidates:        {t_eval:7.3f} s "
          f"({500 * len(fd.t) / t_eval / 1e6:.2f} M candidate-steps/s), feasible "
          f"{int(ev.feasible.sum())}/500")
    print(f"GA bookkeeping per generation (sort, breed, cache): {t_breed:7.3f} s")
    print(f"one GA generation:                        {t_gen:7.3f} s   (target < 2 s)")

    # baseline: one by one
    base = prob.base
    sets = [prob.motion_set(x, f"c{i}") for i, x in enumerate(X)]
    legs = (prob.legs.base_joints, prob.legs.platform_joints)
    cwa.envelope(fd.f_AA, fd.omega_AA, fd.dt, base, legs=legs, spline=True)
    t0 = time.perf_counter()
    F1 = np.empty(500)
    for i, ms in enumerate(sets):
        env = cwa.envelope(fd.f_AA, fd.omega_AA, fd.dt, ms, legs=legs, spline=True)
        fr = envelope_fractions(env.pos_max, env.pos_min, env.vel_absmax,
                                env.acc_spline_absmax, prob.limits)
        stroke = prob.legs.stroke_usage(env.leg_max, env.leg_min)
        mf = max(float(np.max([fr[k] for k in fr])), float(stroke.max()),
                 float((env.leg_vel_absmax / prob.legs.v_max).max()))
        F1[i] = fitness(ms, max_fraction=mf).F
    t_loop = time.perf_counter() - t0
    if not np.allclose(F1, ev.F, rtol=1e-12, atol=1e-12):
        raise SystemExit("one-by-one and batched fitness differ")
    print(f"one-by-one loop, 500 candidates:          {t_loop:7.3f} s")
    print(f"ratio one-by-one / batched generation:    {t_loop / t_gen:7.1f} x  (target >= 20 x)")
    return t_gen, t_loop / t_gen


def reproduction() -> float:
    recs = read_records(SYNTHETIC_DATA)
    t_all = time.perf_counter()
    for tag, group in (("TRA", "translational"), ("ROT", "rotational"), ("OP", "all")):
        prob = make_problem(recs, "ST", group)
        t0 = time.perf_counter()
        r = optimise(prob, "ga", 1, ga_config=GAConfig())
        print(f"{tag}: GA fitness {r.F:.3f} (thesis Table 4.8 {THESIS_TABLE_4_8[tag]}, ST "
              f"{float(prob.evaluate(prob.base_values()[None]).F[0]):.3f}), "
              f"{r.generations} generations, {r.evaluations} evaluations, "
              f"{time.perf_counter() - t0:.1f} s; {r.stop_reason}")
    total = time.perf_counter() - t_all
    print(f"full TRA/ROT/OP reproduction: {total:.1f} s   (target < 600 s)")
    return total


if __name__ == "__main__":
    one_generation()
    if "--quick" not in sys.argv:
        reproduction()
