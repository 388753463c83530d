"""Protection of the motion platform and the measurement of how close it came to its limits.

``shell`` (the safety shell's parameters and events, thesis sec. 4.2), ``front_end`` (the CWA's
input protected: non-finite samples, input limits, noise low-pass), ``back_end`` (the leg
commands protected: pose filter, reach recovery, emergency washout, the leg tracker;
``drive_with_shell``), ``usage`` (the used fraction of each single-DoF limit and leg stroke,
limit events) and ``stress`` (the actuator-limit stress battery). Imports ``physics``,
``records`` and ``cwa``.
"""
