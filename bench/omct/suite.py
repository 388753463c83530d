"""The whole OMCT of one motion set: the engines over every test point, their differences,
and the points where prediction and measurement disagree (with a cause where the data tell it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from bench.omct.definition import OmctDefinition, OmctTest, load_definition
from bench.omct.engines import PointResult, cwa_engine, linear_engine, sinacori_points
from cwa.errors import InputError
from cwa.motion_set import MotionSet

ENGINES = ("linear", "cwa", "mujoco")
DISTORTION_FLAG = 0.05  # harmonic distortion above which a point is flagged as non-linear


MujocoEngine = Callable[..., tuple[dict[int, list[PointResult]], dict]]


def run_omct(ms: MotionSet, tests: Iterable[OmctTest] | None = None,
             engines: Sequence[str] = ("linear", "cwa"), defn: OmctDefinition | None = None,
             dt: float = 0.01, workers: int | None = None, keep_series: bool = False,
             mujoco_engine: MujocoEngine | None = None, progress=None) -> dict:
    """The OMCT of one motion set as the ``omct.json`` structure (SPEC sec. 4).

    An engine that was not run is absent from each point. ``differences`` per point give
    cwa - linear and mujoco - linear (gain ratio and phase difference) and mujoco - cwa.
    ``progress(points done, points total, label)`` after each group of test points.
    """
    defn = defn or load_definition()
    if workers is not None and (isinstance(workers, bool) or workers < 0):
        raise InputError(f"--workers must be 0 (all cores) or a positive number, got {workers}")
    tests = list(tests) if tests is not None else list(defn.tests)
    bad = [e for e in engines if e not in ENGINES]
    if bad:
        raise InputError(f"unknown engine {bad[0]!r} (engines: {', '.join(ENGINES)})")
    omegas = defn.omegas
    if progress and ("cwa" in engines or "mujoco" in engines):
        progress(0, len(tests) * len(omegas), "CWA pass")  # the total, before the first unit
    lin = linear_engine(ms, tests, omegas) if "linear" in engines else None
    if "mujoco" in engines and mujoco_engine is None:
        raise InputError("the mujoco engine is not available in this build")
    # progress counts test points (tests x frequencies), each done when its slowest engine
    # is: the bench when it runs (the CWA pass before it takes seconds), else the CWA
    cw, series = (cwa_engine(ms, tests, defn, dt, workers, keep_series,
                             progress=None if "mujoco" in engines else progress)
                  if "cwa" in engines or "mujoco" in engines else (None, {}))
    mj, mj_series = (None, {})
    if "mujoco" in engines:
        mj, mj_series = mujoco_engine(ms, tests, defn, dt=dt, workers=workers,
                                      keep_series=keep_series, progress=progress)
        for key, ser in mj_series.items():
            series.setdefault(key, {}).update(ser)
    out_tests = []
    for t in tests:
        pts = []
        for k, w in enumerate(omegas):
            p: dict = {"omega": float(w), "amplitude": defn.amplitude(t, k)}
            if lin is not None:
                H = lin[t.id][k]
                p["linear"] = {"gain": abs(H), "phase_deg": math.degrees(np.angle(H))}
            if cw is not None and "cwa" in engines:
                p["cwa"] = cw[t.id][k].as_dict()
            if mj is not None:
                p["mujoco"] = mj[t.id][k].as_dict()
            p["differences"] = _differences(p)
            pts.append(p)
        out_tests.append({"id": t.id, "input": t.input, "output": t.output,
                          "name": t.name, "unit": t.unit, "gravity": t.gravity,
                          "points": pts})
    result = {"motion_set": ms.name, "engines": [e for e in ENGINES if e in engines],
              "definition_source": defn.source, "parameters": ms.to_dict(), "tests": out_tests,
              "sinacori_1rad_s": sinacori_points(ms)}
    if keep_series:
        result["_series"] = series
    return result


def _phase_diff(a: float, b: float) -> float:
    return (a - b + 180.0) % 360.0 - 180.0


def _differences(p: dict) -> dict:
    d = {}
    for hi, lo in (("cwa", "linear"), ("mujoco", "linear"), ("mujoco", "cwa")):
        if hi in p and lo in p:
            d[f"{hi}-{lo}"] = {"gain_ratio": p[hi]["gain"] / p[lo]["gain"]
                               if p[lo]["gain"] > 0 else float("inf"),
                               "phase_deg": _phase_diff(p[hi]["phase_deg"],
                                                        p[lo]["phase_deg"])}
    return d


def flagged_points(result: dict, gain_tol: float = 0.1, phase_tol: float = 10.0) -> list[dict]:
    """The largest prediction-measurement differences with a cause where the data tell it.

    Each point is compared as cwa - linear (what the CWA's nonlinearity does) and
    mujoco - cwa (what the bench does); mujoco - linear only when the cwa engine was not run.
    """
    rows = []
    for t in result["tests"]:
        for p in t["points"]:
            diffs = p.get("differences", {})
            for key, d in diffs.items():
                if key == "mujoco-linear" and "mujoco-cwa" in diffs:
                    continue  # the sum of the two effects reported on their own
                dg, dp = abs(math.log(d["gain_ratio"])) if 0 < d["gain_ratio"] < math.inf \
                    else math.inf, abs(d["phase_deg"])
                if dg > math.log1p(gain_tol) or dp > phase_tol:
                    hi = key.split("-")[0]
                    causes = []
                    eng = p[hi]
                    if eng.get("tilt_limited_fraction", 0) > 0:
                        causes.append(f"tilt-rate limiting on "
                                      f"{100 * eng['tilt_limited_fraction']:.0f} % of the window")
                    if eng.get("distortion", 0) > DISTORTION_FLAG:
                        causes.append(f"harmonic distortion {100 * eng['distortion']:.0f} %")
                    if hi == "mujoco" and "cwa" in p and not causes:
                        causes.append(_bench_cause(eng.get("bench_path")))
                    if eng.get("leg_usage", 0) >= 1.0:
                        causes.append("leg at the end of its stroke")
                    rows.append({"test": t["id"], "name": t["name"], "omega": p["omega"],
                                 "comparison": key, "gain_ratio": d["gain_ratio"],
                                 "phase_diff_deg": d["phase_deg"],
                                 "cause": "; ".join(causes) or "unexplained",
                                 "_score": dg + math.radians(dp)})
    rows.sort(key=lambda r: -r["_score"])
    for r in rows:
        r.pop("_score")
    return rows


def _bench_cause(bp: dict | None) -> str:
    """The bench's share of a mujoco - cwa difference, from ``bench.omct.attribution``."""
    if not bp:
        return "bench dynamics (not attributed)"
    big = max(bp["terms"], key=lambda x: x["commanded"]["gain"] * x["bench_transfer"]["gain"])
    bt = big["bench_transfer"]
    return (f"bench: its own transfer predicts {bp['predicted_gain_ratio']:.2f}x / "
            f"{bp['predicted_phase_deg']:.1f} deg; largest term {big['term']} "
            f"({big['commanded']['gain']:.3f} of the reference) through the bench's "
            f"{bt['path']} path {bt['gain']:.3f} / {bt['phase_deg']:.1f} deg")
