"""A walk started after the device has stood a while (as every console or bridge start does)
must neither saturate its hip-yaw joints nor fall.

Found by the bridge's flood soak (issue 12: LIMIT and a fall during the walk, with or without
the flood), reproduced here with no bridge at all: on the realistic preset before 0c00472 the
stance hip-yaw loop on the delayed gyro (base yaw damping 300 N m s/rad) turned the pelvis on
its hip-yaw joints as soon as a walk started from a stand of 0.3 s or more (0.5 rad within
0.5 s), into hip-yaw torque saturation (LIMIT) 0.55 s in and a fall 1.5 s in from most start
times; started at once it walked. With 100 N m s/rad it walks from any of these stands.

The drives report their own saturation too (LIMIT latches on 0.2 s of one drive's cut): the
realistic plant's ankle drives cut at each touchdown (up to 62 ms at the default 0.12 m
steps), so the test also judges the defect's own signature by the controller's 50 ms rule:
neither the controller's clip nor the hip-yaw drives cut for 50 ms.
"""

import pytest

from bridge.sim_adapter import make_sim_backend
from core.types import Fault

pytestmark = pytest.mark.slow


HIP_YAW = [0, 6]
"""The hip-yaw joints in joint order (left, right)."""


def _walk_after(plant: str, stand_s: float, walk_s: float = 3.0) -> tuple[int, set[str], int]:
    """Faults and modes seen in the walk, and the longest run of ticks in which the
    controller's clip or a hip-yaw drive cut the torque [ticks]."""
    b = make_sim_backend(plant=plant)
    for _ in range(round(stand_s / b.dt)):
        b.tick()
    b.command("start")
    faults, modes, run, longest = 0, set(), 0, 0
    for _ in range(round(walk_s / b.dt)):
        st = b.tick()
        faults |= st.faults
        modes.add(st.mode)
        run = run + 1 if b.exo.ctl.limited or b.exo.plant.drive_cut[HIP_YAW].any() else 0
        longest = max(longest, run)
    return faults, modes, longest


@pytest.mark.parametrize(("plant", "stand_s"), [("ideal", 0.8), ("realistic", 0.4),
                                                ("realistic", 1.056)])  # fmt: skip
def test_a_walk_started_after_standing_neither_saturates_nor_falls(plant, stand_s):
    faults, modes, longest = _walk_after(plant, stand_s)
    assert not faults & (Fault.LIMIT | Fault.FALL), hex(faults)
    assert longest < 50, longest  # the controller's rule on the defect's joints and its clip
    assert modes == {"walking"}
