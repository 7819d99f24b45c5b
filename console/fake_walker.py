"""A toy kinematic walker for the fake backend: analytic CoM/feet motion and a stick MJCF.

It is a test double, not a plant: the CoM follows a sinusoidal lateral sway and a constant
forward speed, the swing foot moves on a bump, and the legs are posed by planar two-link IK
so the console's 3D view has real joint angles to show. No dynamics, no contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.types import LEFT, RIGHT, ExoState

THIGH = 0.42
"""Thigh length of the toy model [m]."""
SHANK = 0.42
"""Shank length of the toy model [m]."""
ANKLE_H = 0.08
"""Ankle height above the sole [m]."""
HIP_W = 0.10
"""Half the hip width [m]."""
COM_Z = 0.84
"""CoM height while standing and walking [m]."""
SWAY = 0.06
"""Lateral CoM sway amplitude while walking [m]."""

TOY_MJCF = """<mujoco model="toy-exo">
  <worldbody>
    <body name="pelvis" pos="0 0 0.9">
      <freejoint name="root"/>
      <geom name="pelvis" type="box" size="0.08 0.16 0.06" mass="20"/>
      {legs}
    </body>
  </worldbody>
</mujoco>
"""

LEG = """<body name="{s}_thigh" pos="0 {y} 0">
        <joint name="{s}_hip_yaw" axis="0 0 1"/><joint name="{s}_hip_roll" axis="1 0 0"/>
        <joint name="{s}_hip_pitch" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -{t}" size="0.05" mass="8"/>
        <body name="{s}_shank" pos="0 0 -{t}">
          <joint name="{s}_knee" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -{k}" size="0.04" mass="4"/>
          <body name="{s}_foot" pos="0 0 -{k}">
            <joint name="{s}_ankle_pitch" axis="0 1 0"/><joint name="{s}_ankle_roll" axis="1 0 0"/>
            <geom type="box" pos="0.05 0 -{a2}" size="0.15 0.07 {a2}" mass="1"/>
          </body>
        </body>
      </body>"""


def toy_mjcf() -> str:
    """MJCF text of the toy stick model (12 hinges under a free joint, left leg first)."""
    legs = "\n      ".join(
        LEG.format(s=s, y=y, t=THIGH, k=SHANK, a2=ANKLE_H / 2)
        for s, y in (("l", HIP_W), ("r", -HIP_W))
    )
    return TOY_MJCF.format(legs=legs)


def _leg_ik(hip: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """Six joint angles (yaw, roll, pitch, knee, ankle pitch, ankle roll) reaching ``ankle``."""
    d = ankle - hip
    roll = math.atan2(d[1], -d[2])
    dz = -math.hypot(d[1], d[2])
    r = min(math.hypot(d[0], dz), THIGH + SHANK - 1e-6)
    c = (r * r - THIGH**2 - SHANK**2) / (2 * THIGH * SHANK)
    knee = math.acos(max(-1.0, min(1.0, c)))
    alpha = math.atan2(-d[0], -dz)
    pitch = alpha - math.atan2(SHANK * math.sin(knee), THIGH + SHANK * math.cos(knee))
    return np.array([0.0, roll, pitch, knee, -(pitch + knee), -roll])


@dataclass
class WalkCommand:
    """What the toy walker is asked to do."""

    walking: bool = False
    """Whether to step."""
    step_length: float = 0.15
    """Step length [m]."""
    step_duration: float = 1.0
    """Duration of one step [s]."""


class ToyWalker:
    """Analytic walking kinematics advanced by :meth:`advance`."""

    def __init__(self) -> None:
        self.state = ExoState(mode="standing")
        self.cmd = WalkCommand()
        self._feet = [np.array([0.0, HIP_W, 0.0]), np.array([0.0, -HIP_W, 0.0])]
        self._start = [f.copy() for f in self._feet]
        self._t_step = 0.0
        self._push_x = 0.0
        self._stopping = False
        self.steps = 0
        self.set_state(0.0, 0)

    def push(self, dx: float) -> None:
        """Shifts the CoM by ``dx`` [m] (decays over about 0.5 s)."""
        self._push_x += dx

    def request_stop(self) -> None:
        """Stops at the end of the current step."""
        self._stopping = True

    def advance(self, dt: float) -> None:
        """Moves the walker ``dt`` [s] forward."""
        st = self.state
        t = st.t + dt
        self._push_x *= math.exp(-dt / 0.5)
        if st.mode == "walking":
            self._t_step += dt
            if self._t_step >= self.cmd.step_duration:
                self._switch()
        elif self.cmd.walking and not self._stopping:
            st.mode = "walking"
            self._t_step = 0.0
            self._start = [f.copy() for f in self._feet]
        self.set_state(t, st.seq + 1)

    def _switch(self) -> None:
        st = self.state
        self._t_step = 0.0
        self.steps += 1
        st.step_index += 1
        st.stance = RIGHT if st.stance == LEFT else LEFT
        self._start = [f.copy() for f in self._feet]
        if self._stopping or not self.cmd.walking:
            st.mode = "standing"
            self._stopping = False
            self.cmd.walking = False
            sw = 1 - st.stance
            self._feet[sw][0] = self._feet[st.stance][0]
            self._start = [f.copy() for f in self._feet]

    def set_state(self, t: float, seq: int) -> None:
        """Recomputes every derived field of the state at device time ``t`` [s]."""
        st, cmd = self.state, self.cmd
        st.t, st.seq = t, seq
        stance, swing = st.stance, 1 - st.stance
        s = min(self._t_step / cmd.step_duration, 1.0) if st.mode == "walking" else 0.0
        st.phase = s
        if st.mode == "walking":
            target = self._start[stance][0] + cmd.step_length
            w = 10 * s**3 - 15 * s**4 + 6 * s**5
            self._feet[swing][0] = (1 - w) * self._start[swing][0] + w * target
            self._feet[swing][2] = 0.045 * 16 * s * s * (1 - s) ** 2
            sign = 1.0 if stance == LEFT else -1.0
            y = sign * SWAY * math.sin(math.pi * s)
            x = self._feet[stance][0] + (s - 0.5) * cmd.step_length * 0.5
        else:
            y, x = 0.0, 0.5 * (self._feet[0][0] + self._feet[1][0])
            self._feet[swing][2] = 0.0
        com = np.array([x + self._push_x, y, COM_Z])
        st.com = com
        st.cop = self._feet[stance][:2].copy() if st.mode == "walking" else com[:2].copy()
        st.foot_l, st.foot_r = self._feet[0].copy(), self._feet[1].copy()
        st.eta = np.concatenate([com - st.foot_l, com - st.foot_r])
        st.mu = np.concatenate([st.cop - st.foot_l[:2], st.cop - st.foot_r[:2]])
        w = 750.0 * 9.81
        st.force_l = w if stance == LEFT or st.mode != "walking" else 0.0
        st.force_r = w if stance == RIGHT or st.mode != "walking" else 0.0
        pelvis = np.array([com[0], com[1], 0.9])
        st.base = np.array([*pelvis, 1.0, 0.0, 0.0, 0.0])
        q = np.zeros(12)
        for i, side_y in ((0, HIP_W), (1, -HIP_W)):
            hip = pelvis + np.array([0.0, side_y, 0.0])
            ankle = self._feet[i] + np.array([0.0, 0.0, ANKLE_H])
            q[6 * i : 6 * i + 6] = _leg_ik(hip, ankle)
        st.qd = (q - st.q) / 1e-3 if seq else np.zeros(12)
        st.q = q
