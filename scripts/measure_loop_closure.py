"""Measure the loop-closure error of the hexapod model for several constraint settings.

Re-runnable: ``.venv/bin/python scripts/measure_loop_closure.py``. The numbers behind the
``[solver]`` choice in bench/data/assumptions.toml: for each (solimp, solref) variant of the
connect equalities, the largest distance between the two sites of any loop over 6 s runs of
  small (OMCT-sized) inputs: 15.8 rad/s heave (0.5 m/s^2) and roll (0.04 deg, Table 2.4), and
  large inputs: 90 % of the single-DoF reach in surge, pitch, heave and yaw at 0.7 rad/s,
each faded in smoothly (``bench.studies.platform_check.loop_cases``). The servo and everything
else are the AVES platform's (bench/data/platforms/aves.toml).
"""

from __future__ import annotations

import copy
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.physics.drive import drive_batch  # noqa: E402
from bench.physics.geometry import default_geometry  # noqa: E402
from bench.physics.model import load_assumptions, load_model, model_xml  # noqa: E402
from bench.studies.platform_check import loop_cases  # noqa: E402

VARIANTS = [([0.95, 0.99, 0.001, 0.5, 2.0], [0.002, 1.0]),
            ([0.95, 0.99, 0.001, 0.5, 2.0], [0.004, 1.0]),
            ([0.99, 0.999, 0.001, 0.5, 2.0], [0.002, 1.0]),
            ([0.99, 0.999, 0.001, 0.5, 2.0], [0.004, 1.0]),
            ([0.999, 0.9999, 0.001, 0.5, 2.0], [0.002, 1.0])]


def cases(t):
    return loop_cases(default_geometry(), t)


def main() -> None:
    t = np.arange(0, 6.0, 0.01)
    C = cases(t)
    P = np.stack(list(C.values()))
    base = load_assumptions()
    chosen = (base["solver"]["connect_solimp"], base["solver"]["connect_solref"])
    print(f"max loop-closure error [mm] (peak leg force [kN]); chosen: solimp {chosen[0][:2]} "
          f"solref {chosen[1]}")
    for solimp, solref in VARIANTS:
        a = copy.deepcopy(base)
        a["solver"]["connect_solimp"], a["solver"]["connect_solref"] = solimp, solref
        m = load_model(model_xml(default_geometry(), a))
        t0 = time.perf_counter()
        runs = drive_batch(t, P[..., :3], P[..., 3:], model=m, output="physics",
                           loop_error_bound_m=1.0)
        cells = " ".join(f"{n}:{1e3 * r.max_loop_error:.4f}({np.abs(r.force).max() / 1e3:.0f})"
                         for n, r in zip(C, runs, strict=True))
        print(f"solimp {solimp[:2]} solref {solref}: {cells}  [{time.perf_counter() - t0:.1f} s]")


if __name__ == "__main__":
    main()
