"""Joint layout and single-DoF workspace of the hexapod (bench.physics.geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.physics.geometry import Geometry, default_geometry
from bench.physics.kinematics import leg_lengths
from bench.physics.workspace import limits_table, single_dof_limits
from bench.platform.definition import default_platform

# SPEC sec. 3 starting layout and its published reach
SPEC = Geometry(base_radius_m=2.90, platform_radius_m=2.00, base_pair_spacing_deg=7.0,
                platform_pair_spacing_deg=52.0, base_pair_centres_deg=(0.0, 120.0, 240.0),
                platform_pair_centres_deg=(60.0, 180.0, 300.0), neutral_height_m=2.343,
                leg_min_m=2.100, leg_max_m=3.624, leg_velocity_max_m_s=0.75,
                pilot_offset_m=(0.0, 0.0, 0.0))


def test_spec_layout_reproduces_the_published_reach():
    """SPEC sec. 3 lists the reach of its layout; an independent derivation must agree."""
    pos, neg = single_dof_limits(SPEC)
    deg = 180 / math.pi
    assert SPEC.neutral_leg_lengths() == pytest.approx(2.812, abs=1e-3)
    assert pos[0] == pytest.approx(1.27, abs=0.01) and neg[0] == pytest.approx(1.36, abs=0.01)
    assert pos[1] == pytest.approx(1.22, abs=0.01) and neg[1] == pytest.approx(1.22, abs=0.01)
    assert pos[2] == pytest.approx(0.93, abs=0.01) and neg[2] == pytest.approx(0.93, abs=0.01)
    assert pos[3] * deg == pytest.approx(26.4, abs=0.1)
    assert pos[5] * deg == pytest.approx(35.2, abs=0.1)
    # SPEC gives pitch +31.4/-30.3 without stating its sign convention; ours is nose-up
    # positive (ZYX, z down), which gives the same pair the other way round
    assert sorted([pos[4] * deg, neg[4] * deg]) == pytest.approx([30.3, 31.4], abs=0.1)


def test_heave_limits_match_closed_form():
    """Pure heave keeps all legs equal: l^2 = d_h^2 + (h -+ z)^2 solved for z."""
    g = default_geometry().with_(pilot_offset_m=(0.0, 0.0, -0.9))
    B, P = g.joints()
    d_h = np.linalg.norm((P - B)[0, :2])
    h = g.neutral_height_m
    down = h - math.sqrt(g.leg_min_m ** 2 - d_h ** 2)  # +z (NED) shortens the legs
    up = math.sqrt(g.leg_max_m ** 2 - d_h ** 2) - h
    pos, neg = single_dof_limits(g)
    assert pos[2] == pytest.approx(down, abs=1e-9)
    assert neg[2] == pytest.approx(up, abs=1e-9)


def test_limits_are_the_edge_of_reach():
    g = default_geometry()
    pos, neg = single_dof_limits(g)
    for i in range(6):
        for s, a in ((1, pos[i]), (-1, neg[i])):
            for eps, inside in ((-1e-6, True), (1e-6, False)):
                p = np.zeros((1, 6))
                p[0, i] = s * (a + eps)
                L = leg_lengths(p[:, :3], p[:, 3:], g, check=False)
                ok = bool(((L >= g.leg_min_m) & (L <= g.leg_max_m)).all())
                assert ok is inside, (i, s, eps)


def test_each_base_pair_is_split_to_two_platform_pairs():
    """NOTES.md: legs joining joints at the same azimuth leave yaw/sway without stiffness."""
    g = default_geometry()
    B, P = g.joints()
    c = np.asarray(g.pilot_offset_m)
    az_b = np.degrees(np.arctan2((B + c)[:, 1], (B + c)[:, 0]))
    az_p = np.degrees(np.arctan2((P + c)[:, 1], (P + c)[:, 0]))
    for k in range(3):
        d0 = (az_p[2 * k] - az_b[2 * k] + 180) % 360 - 180
        d1 = (az_p[2 * k + 1] - az_b[2 * k + 1] + 180) % 360 - 180
        assert d0 < -10 and d1 > 10  # the two legs of a base pair lean to opposite sides
    # yaw stiffness: the leg-length Jacobian at neutral is well conditioned
    from bench.physics.kinematics import jacobian

    assert np.linalg.cond(jacobian(np.zeros(3), np.zeros(3), g)[0]) < 50


def test_shipped_geometry_meets_table_2_5_within_5_percent():
    g = default_geometry()
    rows = limits_table(g)
    assert len(rows) == 12
    for r in rows:
        assert abs(r["ratio"] - 1) <= 0.05, r
    assert 1.45 - 1e-12 <= g.stroke_m <= 1.55 + 1e-12  # "about 1.5 m", thesis sec. 2.5.1
    assert default_platform().limits.excursion_pos[4] == pytest.approx(math.radians(34))


def test_neutral_is_inside_the_stroke_and_legs_are_equal():
    g = default_geometry()
    Ln = g.neutral_leg_lengths()
    assert np.ptp(Ln) < 1e-12
    assert g.leg_min_m < Ln[0] < g.leg_max_m


def test_invalid_geometry_is_rejected():
    with pytest.raises(ValueError, match="leg_min_m"):
        SPEC.with_(leg_min_m=4.0)
