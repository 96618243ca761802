"""Ground truth of one object in a compiled world, read from MuJoCo's data (world frame, metres).

``World.object_state`` calls ``read_object_state``; the episode grounding, the datagen masks and
the benchmarks read these records.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from manipulation.clearance import outline_points_xy
from manipulation.pick import PickConfig
from sim.objects import geom_aabb_half_extents, geoms_aabb


class ObjectState(NamedTuple):
    """Ground truth of one object (world frame, metres).

    pos_world (3,), quat_wxyz (4,): body frame (footprint centre at the table top when resting);
    center_world (3,): centre of the object's bounding box in its own frame, in world coordinates;
    aabb_min_world, aabb_max_world (3,): exact world axis-aligned bounds of its primitives;
    size_m (3,): extents in the object frame; rest_center_z_m: centre height after reset.
    """

    name: str
    cls: str
    color: str
    instance_id: int
    pos_world: np.ndarray
    quat_wxyz: np.ndarray
    T_world_obj: np.ndarray
    center_world: np.ndarray
    aabb_min_world: np.ndarray
    aabb_max_world: np.ndarray
    size_m: np.ndarray
    rest_center_z_m: float

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "class": self.cls,
            "color": self.color,
            "id": self.instance_id,
            "pos_world": self.pos_world.tolist(),
            "quat_wxyz": self.quat_wxyz.tolist(),
            "center_world": self.center_world.tolist(),
            "aabb_min_world": self.aabb_min_world.tolist(),
            "aabb_max_world": self.aabb_max_world.tolist(),
            "size_m": self.size_m.tolist(),
        }


def read_object_state(
    data, spec, instance_id: int, body_id: int, geoms, geom_ids, rest_center_z_m: float
) -> ObjectState:
    """The ObjectState of the object ``spec`` (its body ``body_id``; primitives ``geoms`` with
    compiled ids ``geom_ids``) in ``data`` (mujoco.MjData, kinematics current)."""
    import mujoco

    T = np.eye(4)
    T[:3, :3] = data.xmat[body_id].reshape(3, 3)
    T[:3, 3] = data.xpos[body_id]
    lo_w, hi_w = [], []
    for g, gid in zip(geoms, geom_ids, strict=True):
        h = geom_aabb_half_extents(g.kind, g.size, data.geom_xmat[gid].reshape(3, 3))
        lo_w.append(data.geom_xpos[gid] - h)
        hi_w.append(data.geom_xpos[gid] + h)
    lo, hi = geoms_aabb(geoms)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, data.xmat[body_id])
    return ObjectState(
        spec.name,
        spec.cls,
        spec.color,
        instance_id,
        data.xpos[body_id].copy(),
        q,
        T,
        T[:3, :3] @ (0.5 * (lo + hi)) + T[:3, 3],
        np.min(lo_w, 0),
        np.max(hi_w, 0),
        hi - lo,
        rest_center_z_m,
    )


def obstacle_outlines(states, exclude: str) -> np.ndarray:
    """Plan-view true outlines (M, 3) [m] of every object state but ``exclude``: circles for
    round classes, the object-frame extent rectangle for the others (a mug's includes its
    handle), each point with the height of that object's top. What the oracle tells the grasp
    planner about the neighbours."""

    round_classes = set(PickConfig().round_classes) | set(PickConfig().rim_classes)
    pts = []
    for s in states:
        if s.name == exclude:
            continue
        xy = outline_points_xy(s.center_world[:2], s.T_world_obj[:2, 0], float(s.size_m[0]),
                               float(s.size_m[1]), s.cls in round_classes)  # fmt: skip
        pts.append(np.column_stack([xy, np.full(len(xy), float(s.aabb_max_world[2]))]))
    return np.concatenate(pts) if pts else np.zeros((0, 3))
