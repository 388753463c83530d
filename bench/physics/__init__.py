"""The motion platform's physics: a platform file's Stewart-Gough hexapod in MuJoCo (default:
AVES).

``geometry`` (the joint layout, ``Geometry``), ``workspace`` (single-DoF limits of a layout),
``fit`` (a semi-regular layout fitted to given limits), ``kinematics`` (inverse and forward
kinematics, Jacobian), ``frames`` (the one conversion between aerospace axes and MuJoCo's z-up
world), ``model`` (the MJCF model generated from a platform and the solver settings, cached by
content hash; ``python -m bench.physics.model`` regenerates models/hexapod.xml, the AVES
model), ``drive`` (poses -> leg commands -> ``mujoco.rollout`` -> measured cues: ``drive``,
``drive_cwa``, ``drive_legs``, ``BenchRun``) and ``response`` (the bench's own gain
and phase per DoF). Imports ``platform``, ``records`` and ``cwa`` only.
"""
