"""The flown task as a project flight-data record: CSV at the pilot station with the provenance
in ``#`` comment lines (jsbsim version, aircraft, task, wind, turbulence, seed, the AFCS, the
pilot gains, the task performance), written atomically by ``bench.records.csvfile``.

The header holds nothing that changes between runs of the same command (no clock time, no
paths), so the same arguments give a byte-identical file.
"""

from __future__ import annotations

import dataclasses
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from bench.flight.fly import FlightResult
from bench.flight.session import AFCS_AERO_RATES, FT, KT
from bench.records.csvfile import csv_text, record_columns, write_csv
from bench.records.flightdata import FlightData, validate

GENERATOR = "hexbench.flight"
TRUTH_UNITS = {"x_dev": "m", "y_dev": "m", "h_dev": "m", "phi": "rad", "theta": "rad",
               "psi": "rad", "board_h": "m"}


def _hexbench_version() -> str:
    try:
        return version("hexbench")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"


def comments(res: FlightResult, made_with: str, truth: bool = True) -> tuple[str, ...]:
    r, c = res.request, res.config
    s = c.site
    w20_kt = r.w20_m_s / KT
    if w20_kt > 0:
        h_ft = s.hover_cg_asl_m / FT
        sig_w = 0.1 * r.w20_m_s
        sig_u = sig_w / (0.177 + 0.000823 * h_ft) ** 0.4
        label = "" if r.turbulence_label.startswith("W20") else f"{r.turbulence_label}, "
        turb = (f"turbulence: {label}MIL-F-8785C low altitude (JSBSim "
                f"turb-type {c.turb_type}), W20 = {w20_kt:g} kt, sigma_w = {sig_w:.3g} m/s, "
                f"sigma_u = sigma_v = {sig_u:.3g} m/s at the hover point; faded in over "
                f"{c.turbulence_fade_in_s:g} s from the record's start")
        if r.task != "hover":
            turb += ", 25 % at the start point growing to all of it over the deck edge"
        turb += ("; rotational gusts sized with the aircraft file's wing span" if
                 c.gust_span_ft is None else f"; rotational gusts sized with a "
                 f"{c.gust_span_ft:g} ft span (the rotor diameter, not the 10.75 ft stub wing)")
    else:
        turb = "turbulence: none"
    g = c.afcs_gains
    rates = ("inertial body rates (a copy of systems/afcs.xml reading "
             + ", ".join(AFCS_AERO_RATES.values()) + ")") if c.afcs == "inertial" else \
        "the air-relative rates of the shipped systems/afcs.xml (gust included)"
    pg = dataclasses.asdict(c.pilot)
    t = res.trim
    lines = [
        "flight data from JSBSim's AH-1S, flown by hexbench's pilot model (not a flight test)",
        f"generator: {GENERATOR} (hexbench {_hexbench_version()}), jsbsim {res.jsbsim_version} "
        "Python bindings, aircraft ah1s (JSBSim's Bell 209/AH-1S: rotor after NASA TM-84281, "
        "AFCS after NASA TP-1285)",
        f"made with: {made_with}",
        f"task: {r.task} (thesis sec. 3.1, Tables 3.2-3.4), sea state {r.sea_state}, "
        f"duration {r.duration_s:g} s",
        f"wind: {r.wind_m_s / KT:g} kt from the ship's heading {s.heading_deg:g} deg "
        "(the helicopter hovers over the ship heading into it)",
        turb,
        f"seed: {r.seed} (JSBSim simulation/randomseed and atmosphere/randomseed; the deck's "
        "wave phases)",
        f"site: {s.lat_deg:g} deg N {s.lon_deg:g} deg E, CG {s.hover_cg_asl_m:.2f} m above "
        "the sea in the hover; JSBSim step "
        f"{r.dt:g} s, record {r.rate_hz:g} Hz (every {r.sub} frame(s)), pilot every "
        f"{r.pilot_every} frames",
        f"AFCS: roll, pitch and yaw channels engaged, damping on {rates}; gains (ap/afcs/adj) "
        f"roll {g.roll_err_ctrl_gain:g}/{g.roll_rate_ctrl_gain:g}, pitch "
        f"{g.pitch_err_ctrl_gain:g}/{g.pitch_rate_ctrl_gain:g}, yaw rate "
        f"{g.yaw_rate_ctrl_gain:g}",
        "pilot gains: " + ", ".join(f"{k} {v:g}" for k, v in pg.items()),
        f"choices: bench/data/flight/flight.toml sha256 {c.sha256}",
        f"trim after the {c.settle.settle_s:g} s settle (no turbulence): collective "
        f"{t['collective']:.4f}, sticks lateral {t['aileron']:.4f} longitudinal "
        f"{t['elevator']:.4f} pedal {t['rudder']:.4f}, roll {math.degrees(t['phi_rad']):.2f} "
        f"deg, pitch {math.degrees(t['theta_rad']):.2f} deg, rotor {t['rotor_rpm']:.1f} rpm",
        *res.performance.lines(),
        "signals: f = a - g at the pilot's eye point in body axes (JSBSim "
        "accelerations/a-pilot-*), body rates velocities/{p,q,r}-rad_sec; t = 0 at trim after "
        "the settled hover; level at rest reads (0, 0, -9.80665) m/s^2 here"
        + ("; extra columns are truth (deviation from the hover board, attitude, board height), "
           "ignored by readers" if truth else ""),
    ]
    return tuple(lines)


def flight_data(res: FlightResult, made_with: str, truth: bool = False) -> FlightData:
    r = res.request
    fd = FlightData(t=res.t, f_AA=res.f_AA, omega_AA=res.omega_AA,
                    source=f"jsbsim ah1s {r.task} seed {r.seed}",
                    comments=comments(res, made_with, truth),
                    meta={"generator": GENERATOR, "task": r.task, "seed": str(r.seed),
                          "jsbsim": res.jsbsim_version, "rating": res.performance.rating})
    return validate(fd, fd.source)


def truth_columns(res: FlightResult) -> dict[str, np.ndarray]:
    return {f"{k} [{u}]": res.truth[k] for k, u in TRUTH_UNITS.items()}


def record_text(res: FlightResult, made_with: str, truth: bool = True,
                digits: int | None = None) -> str:
    """The CSV text of the record (``digits`` significant digits; None: round-trip exact)."""
    fd = flight_data(res, made_with, truth)
    return csv_text({**record_columns(fd), **(truth_columns(res) if truth else {})},
                    fd.comments, digits)


def write_record(path: str | Path, res: FlightResult, made_with: str, truth: bool = True,
                 digits: int | None = None) -> Path:
    """Write the record atomically (bench.records.csvfile.write_csv)."""
    fd = flight_data(res, made_with, truth)
    write_csv(path, fd, truth_columns(res) if truth else None, digits)
    return Path(path)


__all__ = ["comments", "flight_data", "record_text", "write_record", "truth_columns"]
