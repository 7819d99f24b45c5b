"""Low-level controller parts, per call, on a frozen mid-step state (default profile, 0.12 m).

Complements ``bench_sim`` (the closed loop while walking): here every part is called
repeatedly on the same measured state in the middle of a single-support step, so the
minimum over the repetitions is the cost without preemption by other processes (this
machine is shared), and the median shows the cost as it is. Also the ZMP preview plan of
a walk chunk (the only planning done inside a tick, once per few steps), against its
per-sample reference loop.

Run: ``ddpc bench controller`` (``--quick`` for fewer repetitions).
"""

from __future__ import annotations

import numpy as np

from tests.bench.common import print_table, summarize, time_calls


def _mid_step_exo():
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton

    exo = SimulatedExoskeleton("default", config=ExoConfig(step_length=0.12))
    exo.command("start")
    while not (exo.ctl.segment.kind == "single" and exo.ctl.step_index >= 1
               and exo.ctl.phase > 0.4):
        exo.tick()
    return exo


def _parts(exo, repeats: int):
    from sim.tasks import OutputKinematics, desired_outputs

    ctl, m = exo.ctl, exo._meas
    q, v, f, t = m.q.copy(), m.v.copy(), m.sole_normal.copy(), m.t
    kin = OutputKinematics()  # the controller's fast path, on its own buffers
    kin.targets(ctl.anchor, ctl.targets.y, ctl.targets.yd, ctl.v_tasks.copy())
    M_sw, com_w, R_p = kin.M_swing, kin.com, kin.R_pelvis
    q_ik = ctl.ik.q.copy()
    v_tasks = ctl.v_tasks.copy()
    return {
        "controller.update (whole)": lambda: ctl.update(t, q, v, f),
        "task outputs desired": lambda: desired_outputs(
            ctl.targets, ctl.segment, ctl.phase, ctl.gait, ctl.swing_start),
        "task targets + velocities": lambda: kin.targets(ctl.anchor, ctl.targets.y,
                                                         ctl.targets.yd, v_tasks),
        "IK linearization (18x18)": lambda: ctl.ik._linearize(ctl.stance, ctl.anchor, M_sw,
                                                              com_w, R_p),
        "IK solve (1 Newton step + qd_d)": lambda: ctl.ik.solve(
            ctl.stance, ctl.anchor, M_sw, com_w, R_p, ctl.v_tasks),
        "passivity law + contact proj.": lambda: ctl.law.torques(
            q, v, q_ik.copy(), ctl.qd_d, ctl.qdd_d, ctl.stance, False),
        "measured task outputs": lambda: ctl.outputs(q),
        "ExoState assembly": lambda: exo._state(m, ctl.law.tau),
    }


def _preview(repeats: int):
    from sim.zmp_preview import PreviewConfig, plan_com, plan_com_reference

    cfg = PreviewConfig(com_height=0.82)
    p = np.repeat(np.random.default_rng(0).uniform(-0.1, 0.1, 8), 1000)
    plan_com(p, cfg)
    fast = time_calls(lambda: plan_com(p, cfg), repeats, warmup=1)
    slow = time_calls(lambda: plan_com_reference(p, cfg), max(3, repeats // 5), warmup=1)
    size = "8 s at 1 ms, 1.6 s preview"
    return [summarize("ZMP preview, one axis", "block recursion (ours)", size, fast),
            summarize("ZMP preview, one axis", "per-sample loop (naive)", size, slow)]


def main(quick: bool = False, quiet: bool = False) -> dict:
    repeats = 300 if quick else 3000
    exo = _mid_step_exo()
    rows, mins = [], {}
    for case, fn in _parts(exo, repeats).items():
        samples = time_calls(fn, repeats)
        rows.append(summarize(case, "ours", "nv=18, 12 outputs", samples))
        mins[case] = float(samples.min())
    prev = _preview(10 if quick else 30)
    if not quiet:
        whole = mins["controller.update (whole)"]
        print_table("low-level controller parts (frozen mid-step state)", rows, {
            "best-of-N controller.update [ms]": f"{whole:.3f} "
            f"(controller alone: {1.0 / whole:.1f}x real time at 1 kHz)",
        })
        print_table("walk planning (once per chunk of steps)", prev)
    return {"parts": [r.as_dict() for r in rows], "best_ms": mins,
            "preview": [r.as_dict() for r in prev]}


if __name__ == "__main__":
    main()
