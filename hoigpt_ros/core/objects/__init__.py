"""Procedural and mesh-backed object models with exact signed distances.

Conventions (shared with the whole project):
  * metres and radians; each object's canonical frame has z up and its origin at the
    centre of its base footprint, so an object resting upright on the table (z = 0) has
    translation z = 0 and identity rotation;
  * articulated objects have one revolute hinge, angle 0 = closed, and every primitive
    belongs to the ``'base'`` part or to the ``'moving'`` part; moving primitives are
    stored at angle 0 and rotated about the hinge (axis and origin in the base frame);
  * primitive sizes follow MuJoCo: box half-extents, cylinder/capsule
    ``[radius, half-length]`` along the primitive's local z, sphere ``[radius]``,
    ellipsoid radii; quaternions in :meth:`ObjectModel.primitives` are ``(w, x, y, z)``
    as MuJoCo wants them (the rest of the project uses ``(x, y, z, w)``).

The signed distance of a procedural object is the minimum over its primitives' exact
signed distances (negative inside). Outside the object that is the exact distance to the
union; inside, where primitives overlap, it is a lower bound of the depth (the depth of
the most-penetrated primitive), which keeps penetration figures conservative.
"""

from __future__ import annotations

from .model import (Grasp, MAX_EXTENT_M, MIN_EXTENT_M, ObjectModel, PARTS, PRIMITIVE_TYPES,
                    Primitive, ProceduralObject, SPEC_VERSION)
from .mesh import MeshObject, load_mesh_object
from .mesh import _closest_on_triangles  # noqa: F401
from .catalog import (Built, ObjectType, Param, get_object, list_objects, make_random_object,
                      object_from_spec)
from .catalog import _REGISTRY  # noqa: F401

__all__ = [
    "Grasp", "MAX_EXTENT_M", "MIN_EXTENT_M", "ObjectModel", "PARTS", "PRIMITIVE_TYPES",
    "Primitive", "ProceduralObject", "SPEC_VERSION", "MeshObject", "load_mesh_object", "Built",
    "ObjectType", "Param", "get_object", "list_objects", "make_random_object", "object_from_spec",
]
