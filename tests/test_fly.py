"""hexbench fly: JSBSim's AH-1S at the pilot station, checked against physics and JSBSim itself.

Every flight here settles a hover first (40 s of simulated flight, a fraction of a second), so
the records are kept short.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from bench.flight.config import load_config
from bench.flight.fly import FlightRequest, fly
from bench.flight.performance import measure
from bench.flight.pilot import Pilot
from bench.flight.record import record_text
from bench.flight.session import AFCS_AERO_RATES, FT, Session, _afcs_copy
from cwa.frames import G0, L_IS

CFG = load_config()


def _gravity_in_body(phi, theta):
    """f of a body at rest: -g rotated into body axes (f = a - g, z down)."""
    return G0 * np.column_stack([np.sin(theta), -np.sin(phi) * np.cos(theta),
                                 -np.cos(phi) * np.cos(theta)])


def _eye_minus_cg_body_m() -> np.ndarray:
    """Eye point relative to the CG in body axes [m], from ah1s.xml (structural frame: x aft,
    y right, z up, inches)."""
    import jsbsim

    root = ET.parse(Path(jsbsim.get_default_root_dir()) / "aircraft/ah1s/ah1s.xml").getroot()
    loc = {e.get("name"): np.array([float(e.find(a).text) for a in "xyz"])
           for e in root.iter("location") if e.get("name") in ("EYEPOINT", "CG")}
    d = (loc["EYEPOINT"] - loc["CG"]) * 0.0254
    return np.array([-d[0], d[1], -d[2]])


def test_pilot_station_specific_force_matches_jsbsim_kinematics():
    """The sign-and-frame test: the recorded f equals a reconstruction from JSBSim's own
    kinematic states, f = C_bn (dv_NED/dt - g) + w_dot x r + w x (w x r) at the eye point,
    sample by sample in moderate turbulence. A sign, axis or unit slip, or pairing a-pilot
    with the wrong frame, is far outside the tolerance (measured below)."""
    names = ["velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
             "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
             "velocities/pi-rad_sec", "velocities/qi-rad_sec", "velocities/ri-rad_sec",
             "accelerations/pidot-rad_sec2", "accelerations/qidot-rad_sec2",
             "accelerations/ridot-rad_sec2"]
    rows = {}

    def probe(j, s):
        if j >= -1:
            rows[j] = [s.pm.get_node(n).get_double_value() for n in names]

    res = fly(FlightRequest("hover", wind_kt=30, turbulence="moderate", duration_s=8.0),
              _probe=probe)
    sub = res.request.sub
    dt = res.request.dt
    J = np.array([rows[j] for j in range(-1, max(rows) + 1)])  # row i is frame i - 1
    k = np.arange(1, len(res.t) - 1)  # samples with both neighbour frames
    fr = k * sub + 1
    v = J[:, 0:3] * FT
    a = (v[fr + 1] - v[fr - 1]) / (2 * dt)
    beta = J[fr, 3:6]
    f_cg = np.einsum("nji,nj->ni", L_IS(beta), a - np.array([0.0, 0.0, G0]))
    w, wd = J[fr, 6:9], J[fr, 9:12]
    r = _eye_minus_cg_body_m()
    f_rec = f_cg + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    f = res.f_AA[k]
    err = np.sqrt(((f - f_rec) ** 2).mean(axis=0))
    sig = f.std(axis=0)
    assert sig[1] > 0.3 and sig[2] > 0.5  # the turbulence moves the cues
    # measured: 2.7 / 1.6 / 4.5 % of the signal (central differences of JSBSim's velocities)
    assert np.all(err < 0.06 * sig), (err, sig)
    # one frame off (what reading a-pilot right after each sample's frame would record) it is
    # several times worse: the record pairs a-pilot with the right frame
    fr2 = fr + 1
    a2 = (v[fr2 + 1] - v[fr2 - 1]) / (2 * dt)
    f2 = np.einsum("nji,nj->ni", L_IS(J[fr2, 3:6]), a2 - np.array([0.0, 0.0, G0])) \
        + np.cross(J[fr2, 9:12], r) + np.cross(J[fr2, 6:9], np.cross(J[fr2, 6:9], r))
    err2 = np.sqrt(((f - f2) ** 2).mean(axis=0))
    assert np.all(err2 > 3 * err), (err, err2)
    print("sign-and-frame RMS error", err, "one frame off", err2, "signal", sig)


def test_calm_hover_mean_is_gravity_rotated_by_the_trim_attitude():
    res = fly(FlightRequest("hover", wind_kt=30, duration_s=20.0))
    phi, theta = res.truth["phi"], res.truth["theta"]
    expect = _gravity_in_body(phi, theta).mean(axis=0)
    np.testing.assert_allclose(res.f_AA.mean(axis=0), expect, atol=2e-3)
    # JSBSim's gravity at the site: |f| is standard gravity, so level at rest is (0, 0, -g0)
    assert abs(np.linalg.norm(res.f_AA, axis=1).mean() - G0) < 2e-3
    # the record starts at trim: no rates, the attitude of the settled hover
    assert np.abs(res.omega_AA).max() < math.radians(0.05)
    assert math.degrees(phi[0]) == pytest.approx(math.degrees(res.trim["phi_rad"]), abs=0.01)
    assert -4.0 < math.degrees(phi.mean()) < -1.0  # the AH-1S hovers rolled left


def test_level_at_rest_on_the_ground_reads_minus_g_in_body_axes():
    """On its skids with the rotor stopped, a-pilot is gravity rotated by the skid attitude."""
    with Session(CFG.site, CFG.frame_dt_s, seed=1) as s:
        fdm = s.fdm
        fdm["ic/lat-geod-deg"] = CFG.site.lat_deg
        fdm["ic/terrain-elevation-ft"] = 0.0
        fdm["ic/h-agl-ft"] = 6.3  # reset00.xml's value: on the skids
        assert fdm.run_ic()
        for _ in range(int(5.0 / CFG.frame_dt_s)):
            s.run()
        f = np.array([fdm[f"accelerations/a-pilot-{a}-ft_sec2"] for a in "xyz"]) * FT
        phi, theta = fdm["attitude/phi-rad"], fdm["attitude/theta-rad"]
        assert fdm["velocities/vt-fps"] * FT < 1e-3
    np.testing.assert_allclose(f, _gravity_in_body(phi, theta)[0], atol=3e-3)
    assert abs(math.degrees(theta)) > 0.5  # the skids pitch the nose: a real test of the frame


def test_same_arguments_same_bytes_other_seed_other_gusts():
    req = FlightRequest("hover", wind_kt=20, turbulence="light", duration_s=4.0, seed=3)
    ra = fly(req)
    assert record_text(ra, "test") == record_text(fly(req), "test")
    other = fly(FlightRequest("hover", wind_kt=20, turbulence="light", duration_s=4.0, seed=4))
    np.testing.assert_array_equal(other.f_AA[0], ra.f_AA[0])  # the same calm trim
    assert np.abs(other.f_AA[200:] - ra.f_AA[200:]).max() > 0.1  # other gusts


def test_inertial_afcs_copy_differs_only_in_the_damping_rates(tmp_path):
    import jsbsim

    _afcs_copy(tmp_path)
    shipped = (Path(jsbsim.get_default_root_dir()) / "systems/afcs.xml").read_text()
    copy = (tmp_path / "afcs.xml").read_text()
    for old, new in AFCS_AERO_RATES.items():
        assert old in shipped and old not in copy
        shipped = shipped.replace(old, new)
    assert copy == shipped


def test_gust_span_copy_changes_only_the_wingspan(tmp_path):
    import jsbsim

    from bench.flight.session import _aircraft_copy

    _aircraft_copy(tmp_path, 44.0)
    src = Path(jsbsim.get_default_root_dir()) / "aircraft/ah1s"
    for f in src.rglob("*.xml"):
        new = (tmp_path / "ah1s" / f.relative_to(src)).read_text()
        old = f.read_text()
        if f.name == "ah1s.xml":
            assert old.replace('<wingspan unit="FT">          10.75 </wingspan>',
                               '<wingspan unit="FT">          44 </wingspan>') == new
        else:
            assert new == old


def test_pilot_delays_its_compensatory_commands_not_its_feed_forward():
    g = CFG.pilot
    dt = 0.01
    pl = Pilot(g, (0.0, 0.0, 0.5), dt)
    n = int(round(g.delay_s / dt))
    outs = [pl.step(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0) for _ in range(n + 1)]
    ff = math.atan(2.0 / G0)
    assert outs[0][0] == pytest.approx(ff)  # feed-forward at once
    assert outs[n - 1][0] == pytest.approx(ff)  # the lateral error not yet
    expect = math.atan(g.velocity_bandwidth_rad_s * g.position_bandwidth_rad_s
                       * (1.0 + g.position_integral_rad_s * dt) / G0)
    assert outs[n][0] == pytest.approx(ff + expect)  # one delay later


def test_task_performance_against_table_3_2():
    b = CFG.boundaries
    t = np.arange(0, 60.01, 0.1)
    ft = FT
    dev = np.zeros((len(t), 3))
    heading = np.zeros(len(t))
    assert measure(t, dev, heading, b, None).rating == "desired"
    dev[100, 2] = 7 * ft  # one altitude excursion between the boundaries
    assert measure(t, dev, heading, b, None).rating == "adequate"
    dev[100, 2] = 11 * ft
    assert measure(t, dev, heading, b, None).rating == "not adequate"
    assert measure(t[:200], dev[:200] * 0, heading[:200], b, None, 30.0).rating == \
        "not scored"
    # sidestep from t = 5 s: 18.5 m to go, inside 5 ft from t = 17 s (12 s: desired),
    # inside 10 ft only from 28 s (23 s: adequate), never inside (not adequate)
    for inside5, inside10, rating in ((17.0, 17.0, "desired"), (31.0, 28.0, "adequate"),
                                      (61.0, 61.0, "not adequate")):
        dev = np.zeros((len(t), 3))
        dev[:, 1] = np.where(t < inside10, 18.5, np.where(t < inside5, 8 * ft, 0.0))
        p = measure(t, dev, heading, b, 5.0)
        assert p.rating == rating
        if rating == "desired":
            assert p.stabilised_after_s["desired"] == pytest.approx(12.0)
            assert p.max_dev_m[1] == 0.0 and p.hold_span_s == (pytest.approx(17.0), 60.0)
