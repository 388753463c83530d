"""A bench run: flight data -> CWA -> MuJoCo -> measured cockpit cues, compared and scored.

``bench_run(fd, ms)`` computes everything first (no file is touched); the CLI then writes
``run.json``, ``run.rrd`` and ``run.csv``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import cwa
from bench.records.flightdata import FlightData, resample
from bench.records.output import axis_columns
from bench.safety.usage import run_envelope
from bench.studies.agreement import compare_axes
from cwa.errors import RunFailure
from cwa.frames import G0
from cwa.motion_set import MotionSet

DRIVE_MIN_HZ, DRIVE_MAX_HZ = 50.0, 2000.0
F_AXES, W_AXES = ("x", "y", "z"), ("p", "q", "r")


@dataclass(frozen=True)
class RunResult:
    fd: FlightData  # the record as run (resampled if its rate was outside 50 Hz..2 kHz)
    ms: MotionSet
    cwa: object  # cwa.CWAResult
    bench: object  # bench.physics.drive.BenchRun
    geom: object
    summary: dict
    perceived: dict  # {"aircraft": Perceived, "measured": Perceived}


def _rate_ok(fd: FlightData) -> FlightData:
    r = fd.rate_hz
    if r < DRIVE_MIN_HZ - 1e-9:
        return resample(fd, 100.0)
    if r > DRIVE_MAX_HZ + 1e-9:
        return resample(fd, 1000.0)
    return fd


def bench_run(fd: FlightData, ms: MotionSet, *, tilt: str = "exact",
              shell: bool = True) -> RunResult:
    """``shell`` (default): the safety shell (bench/shell.py) protects the CWA input (front
    end) and the leg commands (back end); its interventions are counted in
    ``limit_events``. ``shell=False`` sends the CWA's poses straight to the legs (OMCT-style
    small-amplitude analysis: no front-end low-pass lag; a pose out of reach is refused)."""
    from bench.physics.drive import drive_cwa
    from bench.physics.geometry import default_geometry
    from cwa.perception import perceive
    from cwa.vmpe import vmpe

    fd = _rate_ok(fd)
    geom = default_geometry()
    events: list = []
    if shell:
        from bench.safety.back_end import drive_with_shell
        from bench.safety.front_end import front_end
        from bench.safety.shell import load_params

        p = load_params(geom)
        fe = front_end(fd.f_AA, fd.omega_AA, fd.dt, p)
        res = cwa.run(fe.f_AA, fe.omega_AA, fd.dt, ms, tilt=tilt)
        run, be = drive_with_shell(res.t, res.S_I, res.beta_S, geom=geom, params=p)
        events = list(fe.events) + list(be.events)
    else:
        res = cwa.run(fd.f_AA, fd.omega_AA, fd.dt, ms, tilt=tilt)
        run = drive_cwa(res, geom=geom)
    dt = fd.dt
    comparison = {
        "measured_vs_predicted": {
            "f": compare_axes(run.f_meas, res.f_SS, dt, F_AXES, "m/s^2"),
            "omega": compare_axes(run.omega_meas, res.omega_SS, dt, W_AXES, "rad/s")},
        "measured_vs_aircraft": {
            "f": compare_axes(run.f_meas, fd.f_AA, dt, F_AXES, "m/s^2"),
            "omega": compare_axes(run.omega_meas, fd.omega_AA, dt, W_AXES, "rad/s")},
        "predicted_vs_aircraft": {
            "f": compare_axes(res.f_SS, fd.f_AA, dt, F_AXES, "m/s^2"),
            "omega": compare_axes(res.omega_SS, fd.omega_AA, dt, W_AXES, "rad/s")},
        "definition": "rms of the difference, Pearson correlation, and the lag of the first "
                      "signal behind the second (cross-correlation peak within +-0.5 s)"}
    v_meas = vmpe(fd.f_AA, fd.omega_AA, run.f_meas, run.omega_meas, dt)
    v_pred = vmpe(fd.f_AA, fd.omega_AA, res.f_SS, res.omega_SS, dt)
    env = run_envelope(res, run, geom)
    shell_doc = _shell_summary(shell, events, fd.dt)
    env["limit_events_by_kind"].update(
        {f"shell_{k}": v for k, v in shell_doc["events_by_kind"].items()})
    env["limit_events"] = int(sum(env["limit_events_by_kind"].values()))
    summary = {
        "motion_set": ms.name, "input": fd.source, "samples": int(len(fd.t)),
        "rate_hz": fd.rate_hz, "duration_s": fd.duration,
        "vmpe": {"measured": v_meas.to_dict(), "predicted": v_pred.to_dict()},
        "vmpe_norm": float(v_meas.VMPE_norm),
        "vmpe_norm_predicted": float(v_pred.VMPE_norm),
        "envelope": env, "limit_events": env["limit_events"],
        "tilt_limited_samples": int(res.envelope.tilt_limited_samples[0]),
        "comparison": comparison,
        "bench": {"max_loop_error [m]": run.max_loop_error,
                  "max_actuator_force [N]": float(np.abs(run.force).max()),
                  "actuator_force_limit [N]": run.force_limit_N},
        "reference_point": "pilot head (CWA reference point = measurement site)",
        "shell": shell_doc,
    }
    perceived = {"aircraft": perceive(fd.f_AA, fd.omega_AA, dt),
                 "measured": perceive(run.f_meas, run.omega_meas, dt),
                 "predicted": perceive(res.f_SS, res.omega_SS, dt)}
    return RunResult(fd, ms, res, run, geom, summary, perceived)


def _shell_summary(enabled: bool, events, dt: float) -> dict:
    """run.json's "shell": on/off, its events (counted in limit_events) and its costs."""
    import math as _m

    from bench.safety.front_end import lowpass_response
    from bench.safety.shell import count_by_kind, load_params

    p = load_params()
    H = lowpass_response(15.8, dt, p)
    return {"enabled": enabled, "events_by_kind": count_by_kind(events),
            "events": [e.to_dict() for e in events[:100]], "events_listed": min(len(events), 100),
            "lowpass_corner [rad/s]": p.lowpass_omega if enabled else None,
            "lowpass_at_15.8_rad_s": ({"gain": float(abs(H)),
                                       "phase_deg": float(_m.degrees(np.angle(H)))}
                                      if enabled else None),
            "definition": "bench/shell.py; event times from the start of the record"}


def run_timeseries(r: RunResult) -> dict[str, np.ndarray]:
    """The exported series (run.csv), unit-bearing headers."""
    fd, res, b = r.fd, r.cwa, r.bench
    cols = {"t [s]": fd.t}
    for i, a in enumerate(F_AXES):
        cols[f"f_{a} [m/s^2]"] = fd.f_AA[:, i]
    for i, a in enumerate(W_AXES):
        cols[f"{a} [rad/s]"] = fd.omega_AA[:, i]
    ang = ("phi", "theta", "psi")
    for name, arr, axes, unit in (
            ("S_I_cmd", res.S_I, F_AXES, "m"), ("beta_S_cmd", res.beta_S, ang, "rad"),
            ("S_I_meas", b.S_I_meas, F_AXES, "m"), ("beta_S_meas", b.beta_S_meas, ang, "rad")):
        axis_columns(cols, name, arr, axes, unit)
    for kind, L in (("cmd", b.leg_cmd), ("meas", b.leg_meas)):
        for i in range(6):
            cols[f"leg_{i + 1}_{kind} [m]"] = L[:, i]
    for name, arr, axes, unit in (
            ("f_pred", res.f_SS, F_AXES, "m/s^2"), ("omega_pred", res.omega_SS, W_AXES, "rad/s"),
            ("f_meas", b.f_meas, F_AXES, "m/s^2"), ("omega_meas", b.omega_meas, W_AXES, "rad/s")):
        axis_columns(cols, name, arr, axes, unit)
    return cols


def log_run_rrd(rec, r: RunResult) -> None:
    from bench.records.rerun_log import log_bench_run
    from cwa.perception import oto_response, table_2_1

    B, P = r.geom.joints()
    res, b = r.cwa, r.bench
    thr = table_2_1()
    rest = float(np.real(oto_response([0.0])[0])) * -G0  # perceived level of (0, 0, -g)
    perceived, thresholds = {}, {}
    for i, a in enumerate(F_AXES):
        key = f"f_{a}"
        perceived[key] = {"aircraft": r.perceived["aircraft"].f[:, i],
                          "simulator": r.perceived["measured"].f[:, i]}
        c = rest if a == "z" else 0.0
        thresholds[key] = (c - thr.otolith[i], c + thr.otolith[i])
    for i, a in enumerate(W_AXES):
        key = f"omega_{a}"
        perceived[key] = {"aircraft": r.perceived["aircraft"].omega[:, i],
                          "simulator": r.perceived["measured"].omega[:, i]}
        thresholds[key] = thr.canal[i]
    log_bench_run(
        rec, t=r.fd.t, base_joints=B, platform_joints=P,
        pose_cmd=np.concatenate([res.S_I, res.beta_S], -1),
        pose_meas=np.concatenate([b.S_I_meas, b.beta_S_meas], -1),
        leg_len_cmd=b.leg_cmd, leg_len_meas=b.leg_meas,
        leg_min=r.geom.leg_min_m, leg_max=r.geom.leg_max_m, pilot_offset=(0.0, 0.0, 0.0),
        f_aircraft=r.fd.f_AA, omega_aircraft=r.fd.omega_AA, f_pred=res.f_SS,
        omega_pred=res.omega_SS, f_meas=b.f_meas, omega_meas=b.omega_meas,
        perceived=perceived, thresholds=thresholds)


def check_finite_summary(summary: dict) -> None:
    """A measured number that is not finite is a failed run (RunFailure, exit 1), not a
    result -- unless it is undefined by definition: a motionless axis's normalised VMPE
    (``cwa.vmpe``; run.json says why, under ``vmpe.*.undefined``)."""
    allowed = set()
    for src, top in (("measured", "vmpe_norm"), ("predicted", "vmpe_norm_predicted")):
        und = summary.get("vmpe", {}).get(src, {}).get("undefined", {})
        allowed |= {f"vmpe.{src}.{k}" for k in und}
        if "VMPE_norm" in und:
            allowed.add(top)

    def walk(x, path):
        if isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{path}.{k}" if path else k)
        elif (isinstance(x, float) and not math.isfinite(x) and "delay" not in path
              and path not in allowed):
            raise RunFailure(f"the run produced a non-finite {path}")
    walk({k: v for k, v in summary.items() if k != "comparison"}, "")
