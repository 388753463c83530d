"""Speed of `hexbench fly`: a 90 s turbulent hover record, generated on one core.

Measures, in the same process and run (the process pinned to one CPU):
  1. ``bench.flight.fly.fly`` of a 90 s hover at 30 kt in moderate turbulence, 100 Hz: the
     whole flight including the 40 s settle before the record (best of 3);
  2. baseline: JSBSim alone stepping the AH-1S for the same number of frames (130 s of
     flight) with fixed controls and no Python pilot or recording: the flight model's floor.
Target (issue 12): the 90 s record at least 100x faster than real time. Printed: the ratio
against real time and the share of the time JSBSim itself takes.

Usage: .venv/bin/python benchmarks/fly.py
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

RECORD_S = 90.0


def jsbsim_alone(frames: int) -> float:
    from bench.flight.config import load_config
    from bench.flight.session import KT, Session

    cfg = load_config()
    with Session(cfg.site, cfg.frame_dt_s, seed=1) as s:
        s.start(30 * KT, {**cfg.trim_at(30 * KT), **cfg.afcs_gains.properties()})
        s.set_turbulence_model(cfg.turb_type, cfg.turb_severity)
        s.node["w20"].set_double_value(30 * KT / 0.3048)
        run = s.run
        t0 = time.perf_counter()
        for _ in range(frames):
            run()
        return time.perf_counter() - t0


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    from bench.flight.config import load_config
    from bench.flight.fly import FlightRequest, fly

    cfg = load_config()
    req = FlightRequest("hover", wind_kt=30, turbulence="moderate", duration_s=RECORD_S)
    fly(FlightRequest("hover", wind_kt=30, duration_s=1.0))  # warm-up: imports, caches
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        res = fly(req)
        best = min(best, time.perf_counter() - t0)
    frames = int(round((cfg.settle.settle_s + RECORD_S) / cfg.frame_dt_s))
    floor = min(jsbsim_alone(frames) for _ in range(3))
    ratio = RECORD_S / best
    print(f"fly: {RECORD_S:g} s record ({len(res.t)} samples, {res.performance.rating}) "
          f"+ {cfg.settle.settle_s:g} s settle in {best:.3f} s on one core: "
          f"{ratio:.0f}x real time (target >= 100x: {'met' if ratio >= 100 else 'NOT met'})")
    print(f"baseline, JSBSim alone for the same {frames} frames: {floor:.3f} s "
          f"({(cfg.settle.settle_s + RECORD_S) / floor:.0f}x real time); the pilot, recording "
          f"and Python loop add {best - floor:.3f} s ({best / floor:.2f}x JSBSim alone)")


if __name__ == "__main__":
    main()
