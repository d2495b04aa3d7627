"""A new hammer in an already compiled handover scene, without recompiling the scene (~15 ms, not ~600).

A hard reset rebuilds the whole MJCF model (two Pandas with their meshes) to change the hammer's size,
density and friction. Only the hammer's own body, geoms and bounding-volume tree depend on those, so
``swap_hammer`` compiles the hammer alone, copies what its compiler computed (sizes, geom poses, mass,
inertia, friction, bounding boxes) into the scene's model, and recomputes the constants that depend on
them (``mj_setConst``: subtree masses, inverse weights, mean inertia). The scene's model then holds what
a hard reset for the same draw would have compiled (tests/envs/test_handover_reset.py).
"""

from __future__ import annotations

import mujoco
from robosuite.models.objects import MujocoObject
from robosuite.models.world import MujocoWorldBase

BODY_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat")
GEOM_FIELDS = (
    "geom_size",
    "geom_rbound",
    "geom_aabb",
    "geom_pos",
    "geom_quat",
    "geom_friction",
    "geom_rgba",
    "geom_solref",
    "geom_solimp",
    "geom_margin",
    "geom_gap",
    "geom_priority",
    "geom_condim",
)
BVH_FIELDS = ("bvh_aabb", "bvh_depth", "bvh_child", "bvh_nodeid")


def compile_alone(obj: MujocoObject) -> mujoco.MjModel:
    """The object in an otherwise empty robosuite world, compiled with the scene's compiler options."""
    world = MujocoWorldBase()
    world.merge_assets(obj)
    world.worldbody.append(obj.get_obj())
    return mujoco.MjModel.from_xml_string(world.get_xml())


def swap_hammer(model: mujoco.MjModel, data: mujoco.MjData, hammer: MujocoObject) -> None:
    """Make ``model``'s hammer (same names, a body of its own) the one ``hammer`` describes.

    ``data`` is clobbered (``mj_setConst`` works in it): reset it afterwards."""
    alone = compile_alone(hammer)
    body, source = model.body(hammer.root_body).id, alone.body(hammer.root_body).id
    if (
        model.body_geomnum[body] != alone.body_geomnum[source]
        or model.body_bvhnum[body] != alone.body_bvhnum[source]
    ):
        raise ValueError(
            f"The new hammer has {alone.body_geomnum[source]} geoms and {alone.body_bvhnum[source]} "
            f"bounding volumes, the scene's {model.body_geomnum[body]} and {model.body_bvhnum[body]}; a "
            "hammer of another build needs a hard reset."
        )
    old_mass = float(model.body_mass[body])
    for name in BODY_FIELDS:
        getattr(model, name)[body] = getattr(alone, name)[source]
    _copy_rows(
        model,
        alone,
        GEOM_FIELDS,
        model.body_geomadr[body],
        alone.body_geomadr[source],
        model.body_geomnum[body],
    )
    target, start, count = model.body_bvhadr[body], alone.body_bvhadr[source], model.body_bvhnum[body]
    _copy_rows(model, alone, BVH_FIELDS, target, start, count)
    # Children count from the body's first node; leaves name their geom by its id in the whole model.
    nodes = model.bvh_nodeid[target : target + count]
    nodes[nodes >= 0] += model.body_geomadr[body] - alone.body_geomadr[source]
    # The compiler's statistics: the mean body mass counts every body but the world.
    model.stat.meanmass += (float(model.body_mass[body]) - old_mass) / (model.nbody - 1)
    mujoco.mj_setConst(model, data)


def _copy_rows(
    model: mujoco.MjModel, alone: mujoco.MjModel, names: tuple[str, ...], target: int, start: int, count: int
) -> None:
    for name in names:
        getattr(model, name)[target : target + count] = getattr(alone, name)[start : start + count]
