"""A walk started after the device has stood a while (as every console or bridge start does)
must not saturate or fall: found by the bridge's flood soak (issue 12), reproduced here with no
bridge at all. Both plants start standing still; the realistic preset (state estimator on the
device's sensors) sways laterally while it stands (CoM 2 cm off in 1 s), and a walk started
0.3 s or more later turns on its hip-yaw joints (0.5 rad within 0.5 s) into hip-yaw torque
saturation (LIMIT) and, from most start times, a fall 1.5 s in. Started at once it walks.
"""

import pytest

from bridge.sim_adapter import make_sim_backend
from core.types import Fault

pytestmark = pytest.mark.slow


def _walk_after(plant: str, stand_s: float, walk_s: float = 3.0) -> tuple[int, set[str]]:
    b = make_sim_backend(plant=plant)
    for _ in range(round(stand_s / b.dt)):
        b.tick()
    b.command("start")
    faults, modes = 0, set()
    for _ in range(round(walk_s / b.dt)):
        st = b.tick()
        faults |= st.faults
        modes.add(st.mode)
    return faults, modes


def test_ideal_plant_walks_after_standing():
    faults, modes = _walk_after("ideal", 0.8)
    assert faults == 0 and modes == {"walking"}


@pytest.mark.xfail(strict=True, reason="realistic preset: hip-yaw saturation when a walk "
                   "starts after standing (reported to the lead by h12, session 5)")  # fmt: skip
def test_realistic_plant_walks_after_standing():
    faults, modes = _walk_after("realistic", 0.8)
    assert not faults & (Fault.LIMIT | Fault.FALL), hex(faults)
    assert "fallen" not in modes
