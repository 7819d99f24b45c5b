"""MJCF text of the exoskeleton+user model: the ONE description MuJoCo and Pinocchio load.

Pure text generation from :func:`sim.device.build_links`; :mod:`sim.model` writes the file.
Contact and solver settings follow the verified recipe (NOTES): 1 ms, implicitfast, elliptic
cones, Newton; sole friction 1.0, solref "0.005 1", solimp "0.95 0.99 0.001"; armature 0.1 and
damping 1 on each hinge. Only the soles collide (with the floor, not with each other); every
other geom is visual (contype = conaffinity = 0, group 1).

The realistic plant may add a passive hinge in series before each hip roll (``hip_flex``, a
:class:`sim.actuation_options.HipFlexibility`): a spring-damper in the hip's frontal plane
on a near-zero-inertia (armature) degree of freedom, the flexibility model of Jiminy. Only
the plant loads that variant; the controller's (Pinocchio) model stays rigid.
"""

from __future__ import annotations

import numpy as np

from sim.device import ARMATURE, DAMPING, SOLE_FORWARD, SOLE_SIZE, DeviceGeometry, Link

SOLREF = "0.005 1"
SOLIMP = "0.95 0.99 0.001"
FRICTION = "1 0.005 0.0001"
TIMESTEP = 0.001
"""Physics time step [s]."""


def _v(x) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.ravel(x))


def _inertial(link: Link) -> str:
    body = link.inertial
    mass = max(body.mass, 1e-6)
    i = body.inertia
    full = (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])
    if body.mass <= 0.0:
        full = (1e-8, 1e-8, 1e-8, 0.0, 0.0, 0.0)
    return f'<inertial pos="{_v(body.com)}" mass="{mass:.12g}" fullinertia="{_v(full)}"/>'


def _visual(link: Link, geo: DeviceGeometry) -> str:
    vis = 'contype="0" conaffinity="0" group="1" density="0"'
    if link.name == "pelvis":
        return f'<geom type="box" size="0.08 {geo.hip_spacing / 2 + 0.04:.6g} 0.06" {vis}/>'
    if link.name == "torso":
        return f'<geom type="box" size="0.06 0.16 0.22" pos="-0.12 0 0.28" {vis}/>'
    if link.segment > 0:
        return (
            f'<geom type="capsule" fromto="0 0 0 0 0 {-link.segment:.6g}" size="0.045" {vis}/>'
        )
    return ""


def _sole(side: str, geo: DeviceGeometry) -> str:
    sx, sy, sz = SOLE_SIZE
    z_bottom = -geo.ankle_height
    return (
        f'<geom name="{side}_sole_geom" type="box" size="{sx / 2:.6g} {sy / 2:.6g} {sz / 2:.6g}" '
        f'pos="{SOLE_FORWARD:.6g} 0 {z_bottom + sz / 2:.6g}" contype="2" conaffinity="0" '
        f'condim="3" friction="{FRICTION}" solref="{SOLREF}" solimp="{SOLIMP}" density="0"/>\n'
        f'<site name="{side}_sole" pos="{SOLE_FORWARD:.6g} 0 {z_bottom:.6g}" size="0.01"/>'
    )


def _flex_joint(joint: str, hip_flex) -> str:
    return (f'<joint name="{joint}_flex" type="hinge" axis="1 0 0" limited="false" '
            f'stiffness="{hip_flex.stiffness:.12g}" damping="{hip_flex.damping:.12g}" '
            f'armature="{hip_flex.inertia:.12g}"/>')


def mjcf_text(name: str, links: tuple[Link, ...], geo: DeviceGeometry, z0: float,
              hip_flex=None) -> str:
    """The MJCF document for the model.

    Args:
        name: Model name (the profile's).
        links: Link specifications in tree order (:func:`sim.device.build_links`).
        geo: The device geometry (sole placement).
        z0: Initial pelvis height in the file [m] (the plant resets it anyway).
        hip_flex: A :class:`sim.actuation_options.HipFlexibility` adds a passive hinge
            ``<joint>_flex`` before each hip roll (the plant's variant); None: rigid.

    Returns:
        MJCF XML text.
    """
    children: dict[str, list[Link]] = {}
    for link in links:
        children.setdefault(link.parent, []).append(link)

    def body_xml(link: Link, indent: str) -> list[str]:
        pos = (0.0, 0.0, z0) if link.parent == "world" else link.pos
        out = [f'{indent}<body name="{link.name}" pos="{_v(pos)}">']
        inner = indent + "  "
        if link.parent == "world":
            out.append(f'{inner}<freejoint name="root"/>')
        elif link.joint is not None:
            lo, hi = link.limits
            if hip_flex is not None and link.joint.endswith("hip_roll"):
                out.append(inner + _flex_joint(link.joint, hip_flex))
            out.append(
                f'{inner}<joint name="{link.joint}" type="hinge" axis="{_v(link.axis)}" '
                f'range="{lo:.6g} {hi:.6g}" limited="true" armature="{ARMATURE}" '
                f'damping="{DAMPING}"/>'
            )
        out.append(inner + _inertial(link))
        vis = _visual(link, geo)
        if vis:
            out.append(inner + vis)
        if link.name.startswith("foot_"):
            out.extend(inner + line for line in _sole(link.name[-1], geo).splitlines())
        for child in children.get(link.name, []):
            out.extend(body_xml(child, inner))
        out.append(f"{indent}</body>")
        return out

    root = children["world"][0]
    motors = "\n".join(
        f'    <motor name="{lk.joint}" joint="{lk.joint}" gear="1"/>' for lk in links if lk.joint
    )
    lines = [
        f'<mujoco model="exo_{name}">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" '
        'solver="Newton" gravity="0 0 -9.81"/>',
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="2" '
        f'friction="{FRICTION}" solref="{SOLREF}" solimp="{SOLIMP}"/>',
        *body_xml(root, "    "),
        "  </worldbody>",
        "  <actuator>",
        motors,
        "  </actuator>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"
