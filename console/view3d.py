"""The device in 3D: each MJCF geom posed by forward kinematics of the reported joint state.

The geometry comes from the same MJCF file the plant and Pinocchio load; a private MjData is
used for kinematics only (``mj_kinematics``: no dynamics, nothing shared with any plant).
The qpos layout is the free joint (position, quaternion w,x,y,z = ``ExoState.base``) then the
12 hinges in ``ExoState.q`` order.

A fallen device is not drawn as posed (only its soles collide in the plant, so its links sink
through the floor): the view hides it and shows a red marker where it fell. The plan path is
drawn only while a planner's plan covers the device's time; a stale or nominal one is hidden.
An unchanged pose (a standing device) is not sent again.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import viser

from core.errors import ModelError
from core.types import ExoState, PlanSegment

COLORS = {"device": (150, 160, 175), "sole": (70, 80, 95), "fallen": (220, 40, 40)}
"""Colours of link geoms, sole boxes and the fallen marker (RGB)."""
POSE_TOL = 1e-5
"""Joint/base change below which the device is not redrawn [m, rad]."""


def lathe(profile: list[tuple[float, float]], segments: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """A mesh of revolution about z from a (z, radius) profile: (vertices, faces)."""
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    verts = np.array([[r * np.cos(a), r * np.sin(a), z] for z, r in profile for a in ang])
    faces = []
    for i in range(len(profile) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, b, d), (a, d, c)]
    return verts.astype(np.float32), np.array(faces, dtype=np.uint32)


def box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box mesh with half sizes ``half`` (3,): (vertices, faces)."""
    s = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    faces = [
        (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
        (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
    ]  # fmt: skip
    return (s * half).astype(np.float32), np.array(faces, dtype=np.uint32)


def geom_mesh(gtype: int, size: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Mesh of one MuJoCo primitive in its own frame (None for planes, which are not drawn)."""
    G = mujoco.mjtGeom
    r = float(size[0])
    if gtype == G.mjGEOM_BOX:
        return box_mesh(size[:3])
    if gtype == G.mjGEOM_CAPSULE:
        h = float(size[1])
        cap = [(h + r * np.sin(a), r * np.cos(a)) for a in np.linspace(0, np.pi / 2, 4)]
        bottom = [(-z, rr) for z, rr in reversed(cap)]
        return lathe([(-h - r, 0.0), *bottom[1:], *cap[:-1], (h + r, 0.0)])
    if gtype == G.mjGEOM_CYLINDER:
        h = float(size[1])
        return lathe([(-h, 0.0), (-h, r), (h, r), (h, 0.0)])
    if gtype in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
        prof = [(-r * np.cos(a), r * np.sin(a)) for a in np.linspace(0, np.pi, 7)]
        verts, faces = lathe(prof)
        if gtype == G.mjGEOM_ELLIPSOID:
            verts = verts * (size[:3] / r).astype(np.float32)
        return verts, faces
    if gtype == G.mjGEOM_PLANE:
        return None
    raise ModelError(f"geom type {gtype} is not drawable in the console; use primitives")


@dataclass(frozen=True)
class ViewNodes:
    """Names of the scene nodes the view maintains (for tests)."""

    geoms: tuple[str, ...]
    """One node per drawn geom."""
    markers: tuple[str, ...]
    """CoM, CoP, feet markers and the plan path."""


class DeviceView:
    """Maintains the device's scene nodes on a Viser server (shared by every client)."""

    def __init__(self, server: viser.ViserServer, mjcf_path: str) -> None:
        self._server = server
        self._model = mujoco.MjModel.from_xml_path(mjcf_path)
        self._data = mujoco.MjData(self._model)
        if self._model.nq != 19:
            raise ModelError(
                f"the 3D view expects a free joint + 12 hinges (nq=19), got nq={self._model.nq}",
                mjcf=mjcf_path,
            )
        scene = server.scene
        scene.add_grid("/ground", width=6.0, height=6.0, cell_size=0.25, position=(1.5, 0, 0))
        self._geoms: list[tuple[int, object]] = []
        for g in range(self._model.ngeom):
            mesh = geom_mesh(int(self._model.geom_type[g]), self._model.geom_size[g])
            if mesh is None:
                continue
            sole = int(self._model.geom_contype[g]) != 0 and mesh is not None
            h = scene.add_mesh_simple(
                f"/device/geom{g}", mesh[0], mesh[1],
                color=COLORS["sole" if sole else "device"], flat_shading=True, opacity=0.6,
            )  # fmt: skip
            self._geoms.append((g, h))
        self._com = scene.add_icosphere("/markers/com", radius=0.035, color=(230, 70, 50))
        self._cop = scene.add_icosphere("/markers/cop", radius=0.025, color=(40, 110, 230))
        self._feet = [
            scene.add_frame(f"/markers/foot_{s}", axes_length=0.12, axes_radius=0.006)
            for s in ("l", "r")
        ]
        self._plan = scene.add_line_segments(
            "/markers/plan", np.zeros((1, 2, 3)), colors=(250, 170, 30), thickness=0.012
        )
        self._fallen = scene.add_box(
            "/markers/fallen", color=COLORS["fallen"], dimensions=(0.9, 0.35, 0.12),
            visible=False,
        )  # fmt: skip
        self.nodes = ViewNodes(
            geoms=tuple(f"/device/geom{g}" for g, _ in self._geoms),
            markers=("/markers/com", "/markers/cop", "/markers/foot_l", "/markers/foot_r",
                     "/markers/plan", "/markers/fallen"),
        )  # fmt: skip
        self._quat = np.zeros(4)
        self._drawn = np.full(19, np.nan)
        self.shown = True
        """Whether the device is drawn (False while fallen)."""
        self.plan_shown = False
        """Whether a plan path is drawn."""

    def update(self, state: ExoState, plan: PlanSegment | None) -> None:
        """Poses every geom and marker from ``state`` and draws ``plan``'s CoM path."""
        fallen = state.mode == "fallen" or not np.isfinite(state.base).all()
        show_plan = (
            plan is not None and not fallen and plan.source != "nominal" and plan.covers(state.t)
        )
        pose = np.concatenate([state.base, state.q])
        moved = not np.allclose(pose, self._drawn, atol=POSE_TOL, rtol=0.0)
        with self._server.atomic():
            if fallen != (not self.shown):
                self._set_fallen(fallen, state)
            if not fallen and moved:
                self._pose(pose)
                self._com.position = state.com.copy()
                self._cop.position = np.array([state.cop[0], state.cop[1], 0.0])
                self._feet[0].position = state.foot_l.copy()
                self._feet[1].position = state.foot_r.copy()
            if show_plan:
                self._plan.points = plan_segments(plan, state)
            if show_plan != self.plan_shown:
                self._plan.visible = self.plan_shown = show_plan

    def _pose(self, pose: np.ndarray) -> None:
        d = self._data
        d.qpos[:] = pose
        mujoco.mj_kinematics(self._model, d)
        for g, h in self._geoms:
            mujoco.mju_mat2Quat(self._quat, d.geom_xmat[g])
            h.position = d.geom_xpos[g].copy()
            h.wxyz = self._quat.copy()
        self._drawn = pose

    def _set_fallen(self, fallen: bool, state: ExoState) -> None:
        self.shown = not fallen
        for _, h in self._geoms:
            h.visible = not fallen
        for m in (self._com, self._cop, *self._feet):
            m.visible = not fallen
        if fallen:
            x, y = (float(v) if np.isfinite(v) else 0.0 for v in state.com[:2])
            self._fallen.position = (x, y, 0.06)
        self._fallen.visible = fallen
        self._drawn = np.full(19, np.nan)  # redraw the pose once it stands again

    def follow(self, client: viser.ClientHandle, state: ExoState) -> None:
        """Points ``client``'s camera at the device from the front-left side."""
        target = np.array([state.com[0], state.com[1], 0.6])
        client.camera.look_at = target
        client.camera.position = target + np.array([1.6, 2.4, 0.9])

    def geom_pose(self, g: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and quaternion (w,x,y,z) of geom ``g`` after the last update."""
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, self._data.geom_xmat[g])
        return self._data.geom_xpos[g].copy(), q


def plan_segments(plan: PlanSegment, state: ExoState) -> np.ndarray:
    """The planned CoM path in the world as (N-1, 2, 3) line segments.

    The plan's CoM is relative to the feet; it is placed on the current stance foot.
    """
    foot, cols = (state.foot_l, slice(0, 3)) if plan.stance == 0 else (state.foot_r, slice(3, 6))
    pts = (foot[None, :] + plan.eta[:, cols]).astype(np.float32)
    if len(pts) < 2:
        pts = np.vstack([pts, pts])
    return np.stack([pts[:-1], pts[1:]], axis=1)
