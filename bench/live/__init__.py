"""The real-time motion system: ``hexbench live``, the bench driven over UDP by a running
flight simulation (thesis sec. 4.2, phase II; AVES's applications talk over UDP, sec. 2.5).

At the level of the studies: imports the shell, physics, records and cwa, never the CLI.
Modules: ``protocol`` (FGNetFDM v24 and hexbench datagrams), ``link`` (the non-blocking
receiver with its bounded queue, the output sender), ``interpolator`` (the pose reference
between samples), ``recorder`` (live.rrd, live_input.csv, the per-sample record),
``session`` (the operating states and the real-time loop: :class:`session.Session`).
"""
