"""Closed-loop benchmark: MuJoCo plant + 1 kHz low-level controller, real-time factor and
the cost of each part (physics, measurement, IK, control law, task kinematics).

Run: ``ddpc bench sim`` (or ``--quick``). Everything runs on one thread of one core (BLAS
threads are pinned to 1 by ``ddpc``); the target is >= 5x real time for the closed loop.

Tables:
    1. Plant parts, standing under a hold controller: one ``Plant.step`` (mj_step2 + sole
       contacts + mj_step1), one measurement refresh, and the sole-contact read in one C call
       (ours: ``mj_rnePostConstraint`` wrenches) against a per-contact Python loop over
       ``mj_contactForce`` (naive).
    2. Closed loop while walking the nominal gait (default profile, 0.12 m, 1 s steps):
       per-call times of each part and their share of the tick; the real-time factor is
       measured on uninstrumented runs (the best of ``RUNS``), in wall-clock time and in this
       thread's CPU time (``time.thread_time``: on a machine shared with other jobs the wall
       figure includes the time the thread waited for a core; the CPU figure does not).
    3. The same walk on the plant with the actuation and contact realism
       (:func:`sim.actuation_options.realistic_mechanics`: torque lag, torque-speed envelope,
       joint friction, hip flexibility, ground friction and softness) beside the ideal one,
       in the same run: ``Plant.step`` per call and the closed-loop real-time factor.
    4. The ideal and the realistic plant (``--plant``; :mod:`sim.plant_presets`: sensing,
       actuation and contact) and the sensing alone (``realistic_sensing_only``) side by side
       in the same run: the closed-loop real-time factor of each (target >= 5x for the
       realistic one), and what the device's sensing path costs per tick on the realistic
       plant (sensor sampling, the delayed read, the state estimator).
"""

from __future__ import annotations

import os
import time
from collections import defaultdict

import mujoco
import numpy as np

from sim.contact import SoleContacts
from sim.model import build_model
from sim.plant import Plant
from sim.profile import load_profile
from tests.bench.common import print_table, summarize, time_calls

TARGET_RTF = 5.0
RUNS = 3
"""Uninstrumented closed-loop runs; the best wall and the best CPU figure are reported."""


def _naive_contacts(m: mujoco.MjModel, d: mujoco.MjData, ids: tuple[int, int]) -> np.ndarray:
    """The Python-loop reference: per-sole force and CoP moment via mj_contactForce."""
    out = np.zeros((2, 5))
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        side = 0 if ids[0] in c.geom else 1 if ids[1] in c.geom else -1
        if side < 0:
            continue
        mujoco.mj_contactForce(m, d, i, f6)
        fw = c.frame.reshape(3, 3).T @ f6[:3]
        if c.geom[0] == ids[side]:
            fw = -fw
        out[side, :3] += fw
        out[side, 3:] += fw[2] * c.pos[:2]
    return out


def _hold_torques(model) -> np.ndarray:
    """Static gravity torques consistent with both soles carrying the weight."""
    import pinocchio as pin

    pm, data, q0 = model.pin_model, model.pin_model.createData(), model.q_stand
    g = pin.computeGeneralizedGravity(pm, data, q0)
    pin.computeJointJacobians(pm, data, q0)
    pin.updateFramePlacements(pm, data)
    J = np.vstack([pin.getFrameJacobian(pm, data, pm.getFrameId(s), pin.LOCAL)
                   for s in model.sole_sites])
    f = np.linalg.lstsq(J[:, :6].T, g[:6], rcond=None)[0]
    return g[6:] - J[:, 6:].T @ f


def bench_plant(quick: bool) -> tuple[list, dict]:
    model = build_model(load_profile("default"))
    plant = Plant(model)
    n = 300 if quick else 3000
    hold = _hold_torques(model)
    size = f"nq=19 nv=18, {plant.data.ncon} contacts"

    def restart():
        if plant.time > 0.5:
            plant.reset_standing()

    rows = [summarize("Plant.step (1 ms)", "mj_step2+contacts+step1", size,
                      time_calls(lambda: plant.step(hold), n, setup=restart))]

    def fresh_truth():
        plant._stale = True
        plant.ground_truth()

    rows.append(summarize("measurement refresh", "in place", "19 q, 18 v, soles, CoM, CoP",
                          time_calls(fresh_truth, n)))
    m, d = plant.mj_model, plant.data
    mujoco.mj_forward(m, d)
    contacts = SoleContacts(m, ("l_sole_geom", "r_sole_geom"))
    ids = (m.geom("l_sole_geom").id, m.geom("r_sole_geom").id)
    xy = d.site_xpos[[m.site("l_sole").id, m.site("r_sole").id], :2].copy()
    rows.append(summarize("sole contacts read", "ours (cfrc_ext wrench)", f"{d.ncon} contacts",
                          time_calls(lambda: contacts.read(d, xy), n)))
    rows.append(summarize("sole contacts read", "naive (mj_contactForce loop)",
                          f"{d.ncon} contacts", time_calls(lambda: _naive_contacts(m, d, ids), n)))
    ref = _naive_contacts(m, d, ids)
    contacts.read(d, xy)
    agree = float(np.abs(ref[:, :3] - contacts.force).max())
    cop_diff = float(np.abs(ref[:, 3:] / ref[:, 2:3] - contacts.cop).max())
    return rows, {"contacts_max_abs_diff_N": agree, "cop_max_abs_diff_m": cop_diff}


def _instrument(obj, name: str, part: str, samples: dict) -> None:
    fn = getattr(obj, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        samples[part].append((time.perf_counter() - t0) * 1e3)
        return out

    setattr(obj, name, timed)


def _make(plant_options=None):
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton

    return SimulatedExoskeleton("default", config=ExoConfig(step_length=0.12),
                                plant_options=plant_options)


def _walk(seconds: float, instrument: bool, exo=None):
    """Walks ``seconds`` (the exoskeleton is built first unless given, outside any timing)."""
    import sim.controller as controller_module
    from sim.walk_session import SessionConfig, walk_session

    exo = exo if exo is not None else _make()
    samples: dict[str, list[float]] = defaultdict(list)
    original = controller_module.desired_outputs
    if instrument:
        _instrument(exo.plant, "step", "physics (Plant.step)", samples)
        _instrument(exo.plant, "_fill", "measurement (state refresh)", samples)
        _instrument(exo.ctl.ik, "solve", "IK (Newton solve)", samples)
        _instrument(exo.ctl.law, "torques", "control law (passivity+contact)", samples)
        _instrument(exo.ctl, "outputs", "kinematics (measured outputs)", samples)
        _instrument(exo.ctl._kin, "targets", "kinematics (IK targets, rates)", samples)
        _instrument(controller_module, "desired_outputs", "tasks (desired outputs)", samples)
        _instrument(exo, "_state", "state (ExoState assembly)", samples)
        _instrument(exo, "tick", "whole tick", samples)
    try:
        metrics = walk_session(exo, SessionConfig(duration=seconds))
    finally:
        controller_module.desired_outputs = original
    return metrics, samples


def _timed_walk(seconds: float, plant_options=None):
    """One uninstrumented walk: metrics, wall time and thread CPU time [s]."""
    exo = _make(plant_options)  # model load and gait planning are not part of the loop's cost
    c0, wall0 = time.thread_time(), time.perf_counter()
    metrics, _ = _walk(seconds, False, exo)
    return metrics, time.perf_counter() - wall0, time.thread_time() - c0


def bench_closed_loop(quick: bool) -> tuple[list, dict]:
    seconds = 3.0 if quick else 11.0
    _walk(1.0, False)  # warm the gait library cache and the imports
    runs = [_timed_walk(seconds) for _ in range(1 if quick else RUNS)]
    metrics = runs[0][0]
    wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
    load = os.getloadavg()
    _, samples = _walk(2.0 if quick else 4.0, True)
    ticks = len(samples["whole tick"])
    tick_total = float(np.sum(samples["whole tick"]))
    rows, shares = [], {}
    for part, s in samples.items():
        arr = np.asarray(s)
        rows.append(summarize(part, f"{len(arr) / ticks:.0f} call(s)/tick", "walking 0.12 m", arr))
        shares[part] = float(arr.sum() / tick_total)
    named = sum(v for k, v in shares.items() if k != "whole tick")  # the parts are disjoint
    shares["other (stance logic, fall check, metrics, loop)"] = max(0.0, 1.0 - named)
    out = {
        "real_time_factor": metrics.time_walked / wall if wall > 0 else float("nan"),
        "real_time_factor_cpu": metrics.time_walked / cpu if cpu > 0 else float("nan"),
        "runs": len(runs),
        "load_average_1min": load[0],
        "walk_real_time_factor_reported": metrics.real_time_factor,
        "fell": metrics.fell,
        "time_walked_s": metrics.time_walked,
        "step_length_mean": metrics.step_length_mean,
        "tick_ms_median": float(np.median(samples["whole tick"])),
        "shares": shares,
    }
    return rows, out


def bench_actuation(quick: bool) -> tuple[list, dict]:
    """Ideal vs actuation+contact realism: Plant.step and the closed loop, side by side."""
    from sim.actuation_options import realistic_mechanics
    from sim.plant import PlantOptions

    model = build_model(load_profile("default"))
    hold = _hold_torques(model)
    n = 300 if quick else 3000
    rows = []
    for label, opts in (("ideal", None), ("actuation realism", PlantOptions(
            **realistic_mechanics()))):
        plant = Plant(model, opts)

        def restart(plant=plant):
            if plant.time > 0.5:
                plant.reset_standing()

        rows.append(summarize("Plant.step (1 ms)", label,
                              f"nq={plant.mj_model.nq}, {plant.data.ncon} contacts",
                              time_calls(lambda plant=plant: plant.step(hold), n, setup=restart)))
    seconds = 3.0 if quick else 11.0
    out = {}
    for label, opts in (("ideal", None), ("actuation", PlantOptions(**realistic_mechanics()))):
        runs = [_timed_walk(seconds, opts) for _ in range(1 if quick else RUNS)]
        wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
        m = runs[0][0]
        out[label] = {"real_time_factor": m.time_walked / wall,
                      "real_time_factor_cpu": m.time_walked / cpu, "fell": m.fell,
                      "time_walked_s": m.time_walked, "step_length_mean": m.step_length_mean}
    return rows, out


def bench_plants(quick: bool) -> tuple[list, dict]:
    """The ideal and the realistic plant in one run: real-time factors and sensing costs."""
    from sim.plant_presets import plant_options, realistic_sensing_only

    seconds = 3.0 if quick else 11.0
    out: dict[str, dict] = {}
    cases = {"ideal": plant_options("ideal"), "realistic": plant_options("realistic"),
             "realistic-sensing": realistic_sensing_only()}
    for name, opts in cases.items():
        runs = [_timed_walk(seconds, opts) for _ in range(1 if quick else RUNS)]
        wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
        m = runs[0][0]
        out[name] = {"real_time_factor": m.time_walked / wall,
                     "real_time_factor_cpu": m.time_walked / cpu, "fell": m.fell,
                     "time_walked_s": m.time_walked, "step_length_mean": m.step_length_mean}
    exo = _make(plant_options("realistic"))
    samples: dict[str, list[float]] = defaultdict(list)
    _instrument(exo.plant.sensors, "sample", "sensors: sample (in Plant.step)", samples)
    _instrument(exo.plant, "sense", "sensors: delayed read", samples)
    _instrument(exo.estimator, "update", "state estimator", samples)
    _instrument(exo, "tick", "whole tick", samples)
    _walk(2.0 if quick else 4.0, False, exo)
    rows = [summarize(part, "realistic plant", "walking 0.12 m", np.asarray(s))
            for part, s in samples.items()]
    tick = float(np.sum(samples["whole tick"]))
    out["sensing_share"] = sum(float(np.sum(s)) for k, s in samples.items()
                               if k != "whole tick") / tick
    return rows, out


def main(quick: bool = False, quiet: bool = False) -> dict:
    plant_rows, plant_out = bench_plant(quick)
    loop_rows, loop_out = bench_closed_loop(quick)
    act_rows, act_out = bench_actuation(quick)
    both_rows, both_out = bench_plants(quick)
    if not quiet:
        print_table("sim plant parts (standing, default profile)", plant_rows,
                    {"ours vs loop, max |force diff| [N]":
                     f"{plant_out['contacts_max_abs_diff_N']:.2e}",
                     "ours vs loop, max |CoP diff| [m] (loop uses mid-penetration points)":
                     f"{plant_out['cop_max_abs_diff_m']:.2e}"})
        notes = {
            "closed-loop real-time factor (uninstrumented, best of "
            f"{loop_out['runs']})":
                f"wall {loop_out['real_time_factor']:.2f}x, thread CPU "
                f"{loop_out['real_time_factor_cpu']:.2f}x (target >= {TARGET_RTF:g}x), "
                f"walked {loop_out['time_walked_s']:.1f} s, fell={loop_out['fell']}, "
                f"step length {loop_out['step_length_mean']:.5f} m",
            "load average (1 min) during the runs":
                f"{loop_out['load_average_1min']:.2f} on {os.cpu_count()} cores",
            "share of tick": ", ".join(f"{k} {v:.0%}" for k, v in loop_out["shares"].items()
                                       if k != "whole tick"),
            "cpu": f"{os.cpu_count()} cores visible, one thread used",
        }
        print_table("closed loop: plant + 1 kHz controller", loop_rows, notes)
        print_table("ideal plant vs actuation+contact realism (same run)", act_rows, {
            f"closed loop, {k}": f"wall {v['real_time_factor']:.2f}x, thread CPU "
            f"{v['real_time_factor_cpu']:.2f}x (target >= {TARGET_RTF:g}x), walked "
            f"{v['time_walked_s']:.1f} s, fell={v['fell']}, step {v['step_length_mean']:.5f} m"
            for k, v in act_out.items()})
        notes = {f"closed loop, {k} plant": f"wall {v['real_time_factor']:.2f}x, thread CPU "
                 f"{v['real_time_factor_cpu']:.2f}x (target >= {TARGET_RTF:g}x), walked "
                 f"{v['time_walked_s']:.1f} s, fell={v['fell']}, step "
                 f"{v['step_length_mean']:.5f} m" for k, v in both_out.items()
                 if k in ("ideal", "realistic", "realistic-sensing")}
        notes["sensing path share of the realistic tick"] = f"{both_out['sensing_share']:.0%}"
        print_table("ideal vs realistic plant (same run)", both_rows, notes)
    return {"plant": [r.as_dict() for r in plant_rows], **plant_out,
            "closed_loop": [r.as_dict() for r in loop_rows], **loop_out,
            "actuation": [r.as_dict() for r in act_rows], "actuation_closed_loop": act_out,
            "plants": [r.as_dict() for r in both_rows], "plants_closed_loop": both_out}


if __name__ == "__main__":
    main()
