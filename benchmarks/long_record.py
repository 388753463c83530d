"""Benchmark: `hexbench run` on long records -- peak memory and wall time against length.

A synthetic record (band-limited turbulence and slow manoeuvres at 100 Hz, made here with a
fixed seed and written to a temporary CSV) of 10 min, 1 h and 3 h runs through the whole
command (`hexbench run -m OP --export csv`, safety shell on), each in a fresh process; the
script prints its peak resident memory and wall time, and the wall time per record-second at
1 h and 3 h against 10 min (1.0 = linear in the length). Target (issue 14): a 3-hour record
under 2 GB, time linear in its length.

    .venv/bin/python benchmarks/long_record.py             # 10 min, 1 h, 3 h (~20 min here)
    .venv/bin/python benchmarks/long_record.py --minutes 10 60
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
G0 = 9.80665
RATE_HZ = 100.0


def write_record(path: Path, minutes: float, seed: int = 1, block: int = 60_000) -> None:
    """Stream a synthetic record to ``path``: second-order low-passed white noise (2 rad/s)
    plus sinusoidal manoeuvres, at trim at t = 0 (a 20 s fade-in)."""
    from scipy.signal import butter, lfilter, lfilter_zi

    rng = np.random.default_rng(seed)
    n = int(round(minutes * 60 * RATE_HZ)) + 1
    b, a = butter(2, 0.3, fs=RATE_HZ)  # 0.3 Hz
    zi = np.tile(lfilter_zi(b, a)[:, None] * 0.0, (1, 6))
    rms = np.array([0.6, 0.6, 0.8, 0.05, 0.05, 0.04]) * 3.0  # before the low-pass
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(f"# synthetic long record for benchmarks/long_record.py (seed {seed})\n")
        fh.write("t [s],f_x [m/s^2],f_y [m/s^2],f_z [m/s^2],p [rad/s],q [rad/s],r [rad/s]\n")
        for k0 in range(0, n, block):
            k = np.arange(k0, min(n, k0 + block))
            t = k / RATE_HZ
            noise, zi = lfilter(b, a, rng.normal(size=(len(k), 6)) * rms, axis=0, zi=zi)
            ramp = np.clip(t / 20.0, 0.0, 1.0)[:, None]
            man = np.column_stack([0.5 * np.sin(2 * np.pi * t / 97.0),
                                   0.7 * np.sin(2 * np.pi * t / 61.0),
                                   0.3 * np.sin(2 * np.pi * t / 43.0),
                                   0.03 * np.sin(2 * np.pi * t / 37.0),
                                   0.02 * np.sin(2 * np.pi * t / 53.0),
                                   0.02 * np.sin(2 * np.pi * t / 71.0)])
            x = ramp * (noise + man)
            x[:, 2] -= G0
            np.savetxt(fh, np.column_stack([t, x]), fmt="%.10g", delimiter=",")


def run_once(csv: Path, out: Path) -> tuple[float, float]:
    """(wall time [s], peak RSS [MB]) of `hexbench run` in a fresh child process."""
    code = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "r = subprocess.run(sys.argv[1:]); dt = time.perf_counter() - t; "
            "m = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024; "
            "print(dt, m, r.returncode)")
    cmd = [sys.executable, "-c", code, str(ROOT / ".venv/bin/hexbench"), "run", str(csv),
           "-m", "OP", "--out", str(out), "--export", "csv", "-q"]
    env = dict(os.environ, RERUN_ANALYTICS_ENABLED="false", CI="1")
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    wall, mem, rc = r.stdout.split()[-3:]
    if rc != "0":
        raise SystemExit(f"hexbench run failed (exit {rc}): {r.stderr[-500:]}")
    return float(wall), float(mem)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[10, 60, 180])
    args = ap.parse_args()
    load = os.getloadavg()[0]
    print(f"machine load (1-min average) at start: {load:.2f} on {os.cpu_count()} CPUs")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for minutes in args.minutes:
            csv = Path(tmp) / f"rec_{minutes:g}min.csv"
            t0 = time.perf_counter()
            write_record(csv, minutes)
            gen = time.perf_counter() - t0
            wall, mem = run_once(csv, Path(tmp) / f"out_{minutes:g}")
            size = os.path.getsize(csv) / 1e6
            rows.append((minutes, wall, mem))
            print(f"{minutes:6g} min record ({size:.0f} MB CSV, made in {gen:.0f} s): "
                  f"wall {wall:7.1f} s, peak RSS {mem:7.0f} MB, "
                  f"{wall / (minutes * 60):.4f} s per record-second", flush=True)
            csv.unlink()
    base = rows[0]
    for minutes, wall, mem in rows[1:]:
        ratio = (wall / minutes) / (base[1] / base[0])
        print(f"time per record-second, {minutes:g} min vs {base[0]:g} min: {ratio:.3f} "
              f"(1.0 = linear); memory {mem / base[2]:.2f}x")
    print(f"peak memory of the longest: {rows[-1][2]:.0f} MB (target < 2048 MB) -- "
          f"{'met' if rows[-1][2] < 2048 else 'NOT met'}")
    print(f"machine load at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
