"""The hexapod's joint layout, as the physics uses it.

The layouts themselves (semi-regular ``Geometry``, ``JointGeometry``) live in
``bench.platform.geometry`` with their conventions; this module re-exports them and gives the
default platform's layout. Any function of the bench that takes a ``geom`` also takes a whole
``bench.platform.definition.Platform``.
"""

from __future__ import annotations

from bench.platform.geometry import Geometry, JointGeometry

__all__ = ["Geometry", "JointGeometry", "default_geometry"]


def default_geometry() -> Geometry:
    """The joint layout of the default platform (the shipped AVES file)."""
    from bench.platform.definition import default_platform

    return default_platform().geometry
