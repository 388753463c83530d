"""How well the pilot model flew the task, against the desired/adequate boundaries of thesis
Table 3.2 (adapted superslide): position and altitude within +/-5 ft (desired) or +/-10 ft
(adequate) of the hover board, a stabilised hover attained within 15 s / 25 s of the start of
the sidestep and held for at least 30 s.

"Stabilised at level L" at time t*: from t* to the end of the record the aircraft stays inside
L's position and altitude boundaries. A level is met when t* is within L's time span after the
sidestep began and at least ``hold_s`` of record follow it. For the hover task the record
starts in a stabilised hover: a level is met when the whole record stays inside it and lasts
at least ``hold_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.flight.config import Boundaries
from bench.flight.session import FT

LEVELS = ("desired", "adequate")


@dataclass(frozen=True)
class TaskPerformance:
    """``rating`` 'desired', 'adequate', 'not adequate' or 'not scored' (record too short);
    per level the time after the
    sidestep's start at which the hover was stabilised (None: never; 0 for the hover task);
    ``max_dev_m`` the largest |deviation| (longitudinal, lateral, altitude) [m] over the hold
    of the best level met (the last ``hold_s`` when none is met); ``hold_span_s`` that span."""

    rating: str
    stabilised_after_s: dict[str, float | None]
    max_dev_m: tuple[float, float, float]
    hold_span_s: tuple[float, float]
    max_heading_dev_deg: float
    boundaries: Boundaries
    manoeuvre_s: float | None

    def lines(self) -> list[str]:
        """Comment lines for the record's header (feet, as Table 3.2 states them)."""
        b = self.boundaries
        lo, hi = self.hold_span_s
        d = [v / FT for v in self.max_dev_m]
        out = [f"task performance (thesis Table 3.2): {self.rating.upper()}"]
        if self.rating == "not scored":
            out[0] += (f" (the record is shorter than the task's {b.hold_s:g} s hold"
                       + (" after the lead-in and the desired time to stabilise)"
                          if self.manoeuvre_s is not None else ")"))
        elif self.manoeuvre_s is not None:
            parts = []
            for lvl, lim in zip(LEVELS, b.stabilise_within_s, strict=True):
                ts = self.stabilised_after_s[lvl]
                parts.append(f"{lvl} boundaries {'never' if ts is None else f'{ts:.1f} s'} "
                             f"after the sidestep began (limit {lim:g} s)")
            out.append("stabilised hover: " + "; ".join(parts))
        out.append(f"max deviation from the hover board over t = {lo:.2f}-{hi:.2f} s: "
                   f"longitudinal {d[0]:.2f} ft, lateral {d[1]:.2f} ft, altitude {d[2]:.2f} ft "
                   f"(desired +/-{b.position_m[0] / FT:g}/{b.altitude_m[0] / FT:g} ft, "
                   f"adequate +/-{b.position_m[1] / FT:g}/{b.altitude_m[1] / FT:g} ft position/"
                   f"altitude, held >= {b.hold_s:g} s); max heading deviation "
                   f"{self.max_heading_dev_deg:.2f} deg (not scored)")
        return out


def _stable_from(inside: np.ndarray) -> int | None:
    """First index from which ``inside`` is True to the end (None if the last one is not)."""
    if not inside[-1]:
        return None
    bad = np.flatnonzero(~inside)
    return 0 if len(bad) == 0 else int(bad[-1]) + 1


def measure(t: np.ndarray, dev_m: np.ndarray, heading_dev_rad: np.ndarray, b: Boundaries,
            manoeuvre_s: float | None, min_duration_s: float = 0.0) -> TaskPerformance:
    """``dev_m`` (N, 3): aircraft minus hover board (longitudinal, lateral, altitude) [m] at
    the record's instants ``t`` [s]; ``manoeuvre_s`` the sidestep's start (None: hover). A
    record shorter than ``min_duration_s`` is rated 'not scored'."""
    a = np.abs(dev_m)
    end = float(t[-1])
    if end - float(t[0]) < min_duration_s - 1e-9:
        return TaskPerformance(rating="not scored", stabilised_after_s=dict.fromkeys(LEVELS),
                               max_dev_m=tuple(float(v) for v in a.max(axis=0)),
                               hold_span_s=(float(t[0]), end),
                               max_heading_dev_deg=float(np.degrees(
                                   np.abs(heading_dev_rad).max())),
                               boundaries=b, manoeuvre_s=manoeuvre_s)
    met, since, spans = [], {}, {}
    for lvl, pos, alt, within in zip(LEVELS, b.position_m, b.altitude_m,
                                     b.stabilise_within_s, strict=True):
        inside = (a[:, 0] <= pos) & (a[:, 1] <= pos) & (a[:, 2] <= alt)
        k = _stable_from(inside)
        if manoeuvre_s is None:
            ok = k == 0 and end - t[0] >= b.hold_s
            since[lvl] = 0.0 if k == 0 else None
            spans[lvl] = (float(t[0]), end)
        else:
            ts = None if k is None else float(t[k]) - manoeuvre_s
            since[lvl] = None if ts is None else max(ts, 0.0)
            ok = ts is not None and ts <= within and end - float(t[k]) >= b.hold_s
            spans[lvl] = (float(t[k]), end) if k is not None else None
        if ok:
            met.append(lvl)
    rating = met[0] if met else "not adequate"
    span = spans[rating] if met else (max(float(t[0]), end - b.hold_s), end)
    sel = (t >= span[0] - 1e-9) & (t <= span[1] + 1e-9)
    return TaskPerformance(rating=rating, stabilised_after_s=since,
                           max_dev_m=tuple(float(v) for v in a[sel].max(axis=0)),
                           hold_span_s=span,
                           max_heading_dev_deg=float(np.degrees(np.abs(heading_dev_rad).max())),
                           boundaries=b, manoeuvre_s=manoeuvre_s)


__all__ = ["TaskPerformance", "measure", "LEVELS"]
