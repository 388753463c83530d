"""Batched CWA throughput: 500 motion sets x 60 s at 100 Hz (issue 2 target).

Prints candidate-steps per second of the compiled kernel (envelope-only mode, what tuning
calls, and full per-sample recording) and the ratio against the straightforward per-sample,
per-set Python loop of ``cwa.reference`` measured in the same run on a few sets (its rate is
per candidate-step, so the ratio does not depend on how many sets the loop runs).
Target: >= 5e6 candidate-steps/s on one core and >= 200x the loop.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("HEXBENCH_THREADS", "1")  # one thread: the one-core figures

import numpy as np  # noqa: E402
from common import candidates  # noqa: E402

import cwa  # noqa: E402
from bench.platform.definition import default_platform  # noqa: E402
from cwa.reference import run_reference  # noqa: E402

B, RATE_HZ, DURATION_S = 500, 100.0, 60.0
LOOP_SETS = 3
SEED = 12


def main() -> None:
    fd_path = os.path.join(os.path.dirname(__file__), "..", "bench", "data", "sidestep_demo.csv")
    from bench.records.csvfile import read_csv

    fd = read_csv(fd_path)
    N = int(DURATION_S * RATE_HZ)
    f, w, dt = fd.f_AA[:N], fd.omega_AA[:N], fd.dt
    params = candidates(B, SEED)
    cwa.envelope(f[:10], w[:10], dt, params)  # compile outside the timing
    cwa.run(f[:10], w[:10], dt, params)

    reps = 3
    t0 = time.perf_counter()
    for _ in range(reps):
        env = cwa.envelope(f, w, dt, params)
    t_env = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    res = cwa.run(f, w, dt, params)
    t_full = time.perf_counter() - t0

    sets = [cwa.load("ST").with_params(**{f"K_HP{a}": params.K_HP[i, j] for j, a in
                                         enumerate(("x", "y", "z", "phi", "theta", "psi"))})
            for i in range(LOOP_SETS)]
    t0 = time.perf_counter()
    for ms in sets:
        run_reference(f, w, dt, ms)
    t_loop = time.perf_counter() - t0

    steps = B * N
    rate_env, rate_full = steps / t_env, steps / t_full
    rate_loop = LOOP_SETS * N / t_loop
    print(f"batched CWA: {B} motion sets x {DURATION_S:g} s at {RATE_HZ:g} Hz "
          f"= {steps:.3g} candidate-steps, one thread")
    print(f"  envelope only : {t_env * 1e3:8.1f} ms  {rate_env:12.4g} candidate-steps/s")
    print(f"  full record   : {t_full * 1e3:8.1f} ms  {rate_full:12.4g} candidate-steps/s")
    print(f"  Python loop   : {t_loop * 1e3:8.1f} ms for {LOOP_SETS} sets  "
          f"{rate_loop:12.4g} candidate-steps/s")
    print(f"  ratio envelope/loop = {rate_env / rate_loop:.0f}x, full/loop = "
          f"{rate_full / rate_loop:.0f}x")
    ok = rate_env >= 5e6 and rate_env / rate_loop >= 200
    print(f"  target >= 5e6 steps/s and >= 200x: {'met' if ok else 'NOT met'}")
    lim = default_platform().limits
    assert np.isfinite(env.max_fraction(lim)).all() and res.S_I.shape == (B, N, 3)


if __name__ == "__main__":
    main()
