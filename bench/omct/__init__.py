"""The Objective Motion Cueing Test (ICAO 9625; thesis sec. 2.4.1, Tables 2.3, 2.4).

``definition`` (the ten tests, their frequencies, amplitudes and signals), ``engines`` (the
linear transfer-function and time-domain CWA engines, first-harmonic analysis), ``mujoco_engine``
(the same demand through the MuJoCo bench), ``suite`` (``run_omct``: every engine over every test
point of a motion set, and the flagged differences), ``attribution`` (where a bench/CWA
difference comes from: the bench's own transfer along each test's paths), ``boundaries``
(sourced fidelity boundary files) and ``report`` (report.html). Imports ``safety``,
``physics``, ``records`` and ``cwa``.
"""
