"""The thesis' tasks as references for the pilot model: hover, sidestep, superslide (sec. 3.1).

* ``hover``: station keeping over the hover board at the hover point, the hover part of the
  adapted superslide (Table 3.2: at least 30 s).
* ``sidestep``: from the hover point 18.5 m to port of the deck centreline (Table 3.3, y_b)
  a lateral reposition to the centreline, then a stabilised hover within the time span of
  Table 3.2 (15 s desired, 25 s adequate), held for 30 s.
* ``superslide``: the sidestep into a hover over the hover board, which moves with the ship
  for the sea state (Table 3.4); the pilot blends the board's motion into his target during
  the translation and then tracks it.

The geometry, the 10 kt minimum-jerk plan, the 5 s lead-in, the turbulence build-up from the
calm side to the deck (sec. 3.2) and the ship's deck model are those of the synthetic
superslide (``bench.records.scenario``: SuperslideTask, DeckModel, SEA_STATES), so the two
generators fly the same task. Everything here is on JSBSim's step grid of the record,
t = 0 at the record's start; ship frame: x forward, y to starboard, height up, relative to
the hover board's rest position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.records.scenario import (
    SEA_STATES,
    DeckModel,
    SuperslideTask,
    deck_motion,
    min_jerk,
)
from cwa.errors import InputError

TASKS = ("hover", "sidestep", "superslide")


@dataclass(frozen=True)
class TaskPlan:
    """References on the step grid ``t`` [s] of the record (arrays of one length).

    ``y_ref``/``vy_ref`` lateral target [m, m/s] (x target: 0); ``ay_ff`` the planned lateral
    acceleration, taken ``lead`` ahead [m/s^2]; ``h_ref``/``vh_ref`` height target above the
    hover point [m, m/s]; ``board_y``/``board_h`` where the hover board is [m] (what the task
    performance is measured against); ``turbulence`` the fraction of the turbulence intensity.
    ``start_y`` [m] where the helicopter hovers at trim; ``manoeuvre_s`` the sidestep's start
    (None for the hover)."""

    name: str
    t: np.ndarray
    y_ref: np.ndarray
    vy_ref: np.ndarray
    ay_ff: np.ndarray
    h_ref: np.ndarray
    vh_ref: np.ndarray
    board_y: np.ndarray
    board_h: np.ndarray
    turbulence: np.ndarray
    start_y: float
    manoeuvre_s: float | None
    sea_state: int

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])


def min_duration_s(task: str, hold_s: float, stabilise_desired_s: float) -> float:
    """Shortest record that can score the task: the hold, after the lead-in and the desired
    time to a stabilised hover for the sidestep and the superslide."""
    if task == "hover":
        return hold_s
    return SuperslideTask().t_start_s + stabilise_desired_s + hold_s


def plan(task: str, t: np.ndarray, sea_state: int, seed: int, fade_in_s: float,
         lead_s: float) -> TaskPlan:
    """The references of ``task`` on the grid ``t`` (from 0, the record's start).
    ``seed`` draws the deck's wave phases (the turbulence has JSBSim's own generator)."""
    if task not in TASKS:
        raise InputError(f"TASK must be one of {', '.join(TASKS)}, got {task!r}")
    if sea_state not in SEA_STATES:
        raise InputError(f"--sea-state must be one of {', '.join(map(str, SEA_STATES))}, "
                         f"got {sea_state!r}")
    if task == "sidestep" and sea_state != 0:
        raise InputError("--sea-state: the sidestep ends over a fixed hover point (sea state "
                         "0); the superslide is the sidestep onto a moving hover board")
    geo = SuperslideTask()
    fade = min_jerk(t / fade_in_s)[0]
    deck = deck_motion(t, SEA_STATES[sea_state], DeckModel(), np.random.default_rng(seed))
    board_y, board_h = deck[:, 0], 0.0 - deck[:, 1]  # the deck model's z is down
    vboard_y, vboard_h = deck[:, 2], 0.0 - deck[:, 3]
    zero = np.zeros_like(t)
    if task == "hover":
        # the ship's motion fades in with the turbulence: the record starts at trim
        dfade = min_jerk(t / fade_in_s)[1] / fade_in_s
        by, bh = fade * board_y, fade * board_h
        return TaskPlan(task, t, by, fade * vboard_y + dfade * board_y, zero, bh,
                        fade * vboard_h + dfade * board_h, by, bh, fade, 0.0, None, sea_state)
    Ts = geo.sidestep_s
    s, ds, _ = min_jerk((t - geo.t_start_s) / Ts)
    y_plan = -geo.y_b_m + geo.y_b_m * s
    v_plan = geo.y_b_m * ds / Ts
    a_ff = geo.y_b_m * min_jerk((t + lead_s - geo.t_start_s) / Ts)[2] / Ts ** 2
    blend, dblend = s, ds / Ts
    y_ref = y_plan + blend * board_y
    vy_ref = v_plan + dblend * board_y + blend * vboard_y
    h_ref = blend * board_h
    vh_ref = dblend * board_h + blend * vboard_h
    # turbulence: fade-in from trim, a fraction at the calm start point, all of it over the
    # deck edge (thesis sec. 3.2; as bench.records.scenario)
    wake = min_jerk((y_plan + geo.y_b_m) / (geo.y_b_m - geo.y_a_m))[0]
    turb = fade * (geo.ambient_fraction + (1 - geo.ambient_fraction) * wake)
    return TaskPlan(task, t, y_ref, vy_ref, a_ff, h_ref, vh_ref, board_y, board_h, turb,
                    -geo.y_b_m, geo.t_start_s, sea_state)


__all__ = ["TASKS", "TaskPlan", "plan", "min_duration_s"]
