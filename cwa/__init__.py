"""hexbench's Classical Washout Algorithm library: pure numpy/scipy/python-control, no MuJoCo."""

from .errors import InputError
from .frames import G0, L_IS, T_S, T_S_inv, gravity_body, specific_force_body
from .motion_set import MotionSet, ParamArrays, load, shipped_names, stack
from .washout import ChunkedCWA, CWAResult, Envelope, envelope, run

__all__ = ["G0", "ChunkedCWA", "CWAResult", "Envelope", "InputError", "L_IS", "MotionSet",
           "ParamArrays", "T_S", "T_S_inv", "envelope", "gravity_body", "load", "run",
           "shipped_names", "specific_force_body", "stack"]
