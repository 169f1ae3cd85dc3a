"""MuJoCo scenes for replaying retargeted plans: robot hand(s), object and table (MjSpec).

The scene starts from the template ``sim/scenes/table_scene.xml`` (table plane at z = 0,
gravity, friction, lights, materials, integrator ``implicitfast`` at a 2 ms step) and adds:

* each robot hand from its URDF (``MjSpec.from_string`` with ``fusestatic`` off so the
  base and fingertip links stay bodies). URDF ``<mimic>`` tags arrive as joint equalities;
  every joint that is not a mimic follower gets a position actuator. The hand base gets a
  free joint and is welded to a mocap body that follows the retargeted wrist path.
* the object from its primitive parts: a mocap body (``object_mode='scripted'``, replayed
  kinematically along the plan) or a free body (``object_mode='free'``, dynamic). The
  moving parts of an articulated object sit in a child body on the hinge joint.

Hand bodies are gravity-compensated: the real wrist is held by an arm and the finger
servos of real hands hold their own weight, so gravity would only add a servo offset.
"""

from __future__ import annotations

from ...core import headless  # noqa: F401  (MUJOCO_GL is set before mujoco loads)
from .description import (ActuatorSettings, CAT_HAND, CAT_OBJECT, CAT_OTHER, CAT_TABLE,
                          HandBinding, HandDescription, HandScene, OBJECT_MODES, ObjectBinding,
                          ObjectGeometry, PRIMITIVE_TYPES, SCENE_TEMPLATE, SIDES, SceneOptions,
                          describe_hand, hand_from_urdf, object_for_sequence, object_geometry,
                          resource_dir)
from .build import build_scene
from .state import (ProbeSpheres, object_lowest_z, object_state, probe_spheres, set_hand_pose,
                    set_object_pose)

__all__ = [
    "ActuatorSettings", "CAT_HAND", "CAT_OBJECT", "CAT_OTHER", "CAT_TABLE", "HandBinding",
    "HandDescription", "HandScene", "OBJECT_MODES", "ObjectBinding", "ObjectGeometry",
    "PRIMITIVE_TYPES", "SCENE_TEMPLATE", "SIDES", "SceneOptions", "describe_hand",
    "hand_from_urdf", "object_for_sequence", "object_geometry", "resource_dir", "build_scene",
    "ProbeSpheres", "object_lowest_z", "object_state", "probe_spheres", "set_hand_pose",
    "set_object_pose",
]
