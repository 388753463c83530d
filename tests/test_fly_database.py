"""The shipped JSBSim database (bench/data/flight/records) regenerates byte for byte from its one
script, and the pilot model flew every case within the adequate boundaries of Table 3.2."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

from bench.flight.session import jsbsim_version
from bench.records.csvfile import read_csv

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("make_flight_database",
                                              ROOT / "scripts" / "make_flight_database.py")
mfd = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = mfd  # its dataclasses look their module up
spec.loader.exec_module(mfd)


def test_shipped_database_is_small_and_readable():
    files = sorted(mfd.OUT_DIR.glob("*.csv"))
    assert [f.stem for f in files] == sorted(c.name for c in mfd.CASES)
    assert sum(f.stat().st_size for f in files) < 5_000_000
    winds = set()
    for f in files:
        fd = read_csv(f)
        assert fd.duration == pytest.approx(60.0) and fd.rate_hz == pytest.approx(100.0)
        head = "\n".join(fd.comments)
        winds.add(float(re.search(r"wind: ([\d.]+) kt", head).group(1)))
        assert re.search(r"task performance \(thesis Table 3.2\): (DESIRED|ADEQUATE)", head)
    assert min(winds) <= 22 and max(winds) >= 49  # the thesis' database: 22-49 kt


@pytest.mark.slow
def test_database_regenerates_byte_identically_within_adequate():
    first = (mfd.OUT_DIR / f"{mfd.CASES[0].name}.csv").read_text(encoding="utf-8")
    made_by = re.search(r"jsbsim (\S+) Python bindings", first).group(1)
    if made_by != jsbsim_version():
        pytest.skip(f"the database was made with jsbsim {made_by}, {jsbsim_version()} is "
                    "installed: byte identity only holds for the same flight model build")
    for case in mfd.CASES:
        res, text = mfd.record(case)
        shipped = (mfd.OUT_DIR / f"{case.name}.csv").read_text(encoding="utf-8")
        assert text == shipped, f"{case.name} differs from the shipped file"
        assert res.performance.rating in ("desired", "adequate"), case.name


def test_49kt_hover_leaves_rot_nothing_feasible_and_tune_still_reports(tmp_path):
    """A finding on the shipped database: on the 49 kt hover ST's tilt coordination alone
    (roll gains 0) exceeds AVES' roll acceleration (the spline through the rate-limited
    tilt), so no ROT set is feasible; `hexbench tune` says so and still writes its files."""
    import json

    import numpy as np
    from typer.testing import CliRunner

    import cwa
    from bench.cli import app
    from bench.studies.problem import read_records, set_problem

    rec = mfd.OUT_DIR / "hover_49kt.csv"
    no_roll = cwa.load("ST").with_params(K_HPphi=0.0, K_HPtheta=0.0, K_HPpsi=0.0)
    ev = set_problem(no_roll, read_records([rec])).evaluate(np.zeros((1, 0)))
    assert not ev.feasible[0] and ev.fractions["acceleration"][0, 3] > 1.0  # roll
    out = tmp_path / "t"
    r = CliRunner().invoke(app, ["tune", "--data", str(rec), "--tune", "rotational",
                                 "--population", "10", "--generations", "1",
                                 "--robustness-seeds", "none", "--no-bench-check",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "no feasible motion set found" in r.output
    assert json.loads((out / "tune.json").read_text())["best_fitness"] is None
    assert (out / "convergence.png").stat().st_size > 1000
