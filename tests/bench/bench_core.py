"""Benchmarks of the planner side (core): G fit, online update, DDPC step, LIP-MPC step, and
the predictor family (:mod:`tests.bench.bench_predictors`: fit times, closed-loop accuracy).

Each case runs side by side with a naive implementation in the same process: numpy pinv
refit for G; OSQP set up from scratch every step on the uncondensed problem (mu and eta as
variables, G as equality rows) for DDPC. Data: a noisy LIP walking record in the eta/mu
representation (core.synthetic), references offset from the recorded future so the QP works.
"""

from __future__ import annotations

import time

import numpy as np

from core.ddpc import DDPCPlanner
from core.hyper import HARDWARE_SET, PAPER_DEFAULTS, Hyperparameters
from core.lip_mpc import LIPMPC
from core.model import DataDrivenModel, split_hankel
from core.online import OnlineModel
from core.synthetic import PeriodicLipGait, lip_walk_data
from tests.bench.common import Timing, print_table, summarize, time_calls
from tests.bench.ddpc_naive import solve_uncondensed

try:
    import daqp  # noqa: F401

    HAVE_DAQP = True
except ImportError:
    HAVE_DAQP = False

SETS = {"paper": PAPER_DEFAULTS, "hardware": HARDWARE_SET}


def _timed(fn, reps: int, warmup: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread-CPU time of ``reps`` calls [ms]. On a shared machine the CPU time
    shows the cost of the computation itself; the wall time adds waiting for a core."""
    for _ in range(warmup):
        fn()
    wall, cpu = np.empty(reps), np.empty(reps)
    for i in range(reps):
        c0, t0 = time.thread_time(), time.perf_counter()
        fn()
        wall[i], cpu[i] = time.perf_counter() - t0, time.thread_time() - c0
    return wall * 1e3, cpu * 1e3


def _cpu_note(cpu: np.ndarray) -> str:
    return f"thread CPU time median {np.median(cpu):.3f} ms, p99 {np.percentile(cpu, 99):.3f} ms"


def _sizes(hp: Hyperparameters) -> str:
    rows = 10 * hp.t_ini + 4 * hp.N
    return (
        f"T={hp.T} Tini={hp.t_ini} N={hp.N}: Phi {rows}x{hp.T - hp.depth + 1}, G {6 * hp.N}x{rows}"
    )


def _naive_pinv(u: np.ndarray, y: np.ndarray, hp: Hyperparameters) -> np.ndarray:
    b = split_hankel(u, y, hp.t_ini, hp.N)
    return b.yf @ np.linalg.pinv(b.phi)


def bench_fit(quick: bool) -> tuple[list[Timing], dict]:
    rows, extra = [], {}
    for name, hp in SETS.items():
        mu, eta = lip_walk_data(hp.T, hp.dt, seed=1)
        reps = (10 if quick else 60) if name == "paper" else (5 if quick else 20)
        ours, ours_cpu = _timed(
            lambda mu=mu, eta=eta, hp=hp: DataDrivenModel.fit(mu, eta, hp.t_ini, hp.N), reps
        )
        naive = time_calls(
            lambda mu=mu, eta=eta, hp=hp: _naive_pinv(mu, eta, hp), max(reps // 2, 3)
        )
        model = DataDrivenModel.fit(mu, eta, hp.t_ini, hp.N)
        G_ref = _naive_pinv(mu, eta, hp)
        rel = np.linalg.norm(model.G - G_ref) / np.linalg.norm(G_ref)
        rows.append(summarize(f"G fit ({name})", f"ours ({model.method})", _sizes(hp), ours))
        rows.append(summarize(f"G fit ({name})", "naive numpy pinv", _sizes(hp), naive))
        extra[f"fit {name}"] = (
            f"||G - G_pinv|| / ||G_pinv|| = {rel:.1e}, cond(Phi) = {model.cond:.1e}; ours: "
            + _cpu_note(ours_cpu)
        )
    return rows, extra


def bench_online(quick: bool) -> tuple[list[Timing], dict]:
    rows, extra = [], {}
    for name, hp in SETS.items():
        # not a multiple of the refresh interval (50): the drift shown is 40 updates old
        n_up = (90 if quick else 290) if name == "paper" else (40 if quick else 140)
        mu, eta = lip_walk_data(hp.T + n_up + 10, hp.dt, seed=2)
        online = OnlineModel(mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N)  # exact refresh every 50
        out, out_cpu = np.empty(n_up), np.empty(n_up)
        for i in range(n_up):
            k = hp.T + i
            c0, t0 = time.thread_time(), time.perf_counter()
            online.update(mu[k], eta[k])
            out[i] = (time.perf_counter() - t0) * 1e3
            out_cpu[i] = (time.thread_time() - c0) * 1e3
        lo = n_up
        batch = DataDrivenModel.fit(
            mu[lo : lo + hp.T], eta[lo : lo + hp.T], hp.t_ini, hp.N, lam=online.lam
        )
        rel = np.linalg.norm(online.G - batch.G) / np.linalg.norm(batch.G)
        reps = 3 if quick else 10
        naive = time_calls(
            lambda hp=hp, mu=mu, eta=eta: _naive_pinv(mu[: hp.T], eta[: hp.T], hp), reps
        )
        refit = time_calls(
            lambda hp=hp, mu=mu, eta=eta, lam=online.lam: DataDrivenModel.fit(
                mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N, lam=lam
            ),
            reps,
        )
        rows.append(
            summarize(f"online update ({name})", "ours rank-1 x2, refresh/50", _sizes(hp), out)
        )
        rows.append(summarize(f"online update ({name})", "ours batch refit", _sizes(hp), refit))
        rows.append(summarize(f"online update ({name})", "naive pinv refit", _sizes(hp), naive))
        extra[f"online {name}"] = (
            f"after {n_up} updates ||G - G_batch|| / ||G_batch|| = {rel:.1e}; ours: "
            + _cpu_note(out_cpu)
        )
    return rows, extra


def _problems(hp: Hyperparameters, steps: int, seed: int = 0):
    """Past windows and references along a record; CoP boxes of the stance sole."""
    mu, eta = lip_walk_data(hp.T + steps + hp.N + 40, hp.dt, seed=seed)
    model = DataDrivenModel.fit(mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N, ridge=hp.ridge)
    h = np.array(hp.cop_half_extent)
    feet = np.array([[0.0, 0.1], [0.0, -0.1]])
    per = max(round(0.5 / hp.dt), 1)
    probs = []
    for k in range(hp.T + 20, hp.T + 20 + steps):
        st = (np.arange(k, k + hp.N) // per) % 2
        ps = feet[st]
        r_mu = np.c_[ps - feet[0], ps - feet[1]]
        lb = np.c_[ps - feet[0] - h, ps - feet[1] - h]
        probs.append(
            (
                mu[k - hp.t_ini : k],
                eta[k - hp.t_ini : k],
                eta[k : k + hp.N] + 0.01,
                r_mu,
                lb,
                lb + 2 * np.r_[h, h],
            )
        )
    return model, probs


def _run_planner(planner: DDPCPlanner, probs: list, warm: int = 5):
    results, times, cpu = [], [], []
    for i, p in enumerate(probs):
        c0, t0 = time.thread_time(), time.perf_counter()
        res = planner.step(*p, shift=1)
        dt, dc = (time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3
        if i >= warm:
            times.append(dt)
            cpu.append(dc)
            results.append(res)
    return np.array(times), np.array(cpu), results


def _plan_stats(results: list, cpu: np.ndarray) -> str:
    its = [r.iterations for r in results]
    fails = sum(not r.ok for r in results)
    return f"iters median {np.median(its):.0f} max {max(its)}, failures {fails}; " + _cpu_note(cpu)


def bench_ddpc(quick: bool) -> tuple[list[Timing], dict]:
    rows, extra = [], {}
    steps = 60 if quick else 400
    # ---- paper set, N = 20
    hp = PAPER_DEFAULTS
    model, probs = _problems(hp, steps)
    variants = [("ours OSQP condensed", hp)]
    if HAVE_DAQP:
        variants.append(("ours DAQP condensed", hp.replace(solver="daqp")))
    ref_results = None
    for label, h in variants:
        planner = DDPCPlanner(model, h)
        t, cpu, res = _run_planner(planner, probs)
        rows.append(summarize("DDPC step N=20 (paper)", label, f"{planner.size}", t))
        extra[f"N=20 {label}"] = _plan_stats(res, cpu)
        if ref_results is None:
            ref_results = res
        else:
            dmu = max(np.abs(a.mu - b.mu).max() for a, b in zip(res, ref_results, strict=True))
            extra[f"N=20 {label}"] += f", max |mu - mu_osqp| {dmu:.1e} m"
    n_naive = 20 if quick else 100
    naive_t = []
    for p in probs[:n_naive]:
        t0 = time.perf_counter()
        r = solve_uncondensed(model, hp, *p)
        naive_t.append((time.perf_counter() - t0) * 1e3)
    rows.append(
        summarize(
            "DDPC step N=20 (paper)",
            "naive OSQP uncondensed",
            "setup every step",
            np.array(naive_t),
        )
    )
    extra["N=20 naive"] = f"last status {r.status}"
    # ---- hardware set, N = 100: unblocked, move-blocked, quality loss
    hw = HARDWARE_SET
    model, probs = _problems(hw, steps // 2)
    full_hp = hw.replace(move_block=1, com_bound_stride=1)
    full = DDPCPlanner(model, full_hp)
    t_full, cpu_full, res_full = _run_planner(full, probs)
    rows.append(summarize("DDPC step N=100 (hardware)", "OSQP unblocked", f"{full.size}", t_full))
    extra["N=100 OSQP unblocked"] = _plan_stats(res_full, cpu_full)
    hw_variants = [("OSQP blocked b=5 s=5", hw)]
    if HAVE_DAQP:
        hw_variants.append(("DAQP blocked b=5 s=5", hw.replace(solver="daqp")))
        hw_variants.append(("DAQP unblocked", full_hp.replace(solver="daqp")))
    for label, h in hw_variants:
        planner = DDPCPlanner(model, h)
        t, cpu, res = _run_planner(planner, probs)
        rows.append(summarize("DDPC step N=100 (hardware)", label, f"{planner.size}", t))
        extra[f"N=100 {label}"] = _plan_stats(res, cpu) + _quality(res, res_full, probs[5:])
    n_naive = 5 if quick else 20
    naive_t = []
    for p in probs[:n_naive]:
        t0 = time.perf_counter()
        solve_uncondensed(model, full_hp, *p)
        naive_t.append((time.perf_counter() - t0) * 1e3)
    rows.append(
        summarize(
            "DDPC step N=100 (hardware)",
            "naive OSQP uncondensed",
            "setup every step",
            np.array(naive_t),
        )
    )
    return rows, extra


def _quality(res: list, ref: list, probs: list) -> str:
    """Plan quality versus the unblocked plan: eq. 6 cost change, deviations, CoP violation."""
    ok = [(a, b, p) for a, b, p in zip(res, ref, probs, strict=True) if a.ok and b.ok]
    if not ok:
        return ", no comparable plans"
    inc = np.array([(a.cost - b.cost) / max(b.cost, 1e-12) for a, b, _ in ok]) * 100
    dmu = max(np.abs(a.mu - b.mu).max() for a, b, _ in ok)
    deta = max(np.abs(a.eta - b.eta).max() for a, b, _ in ok)
    viol = np.array([np.maximum(np.maximum(p[4] - a.mu, a.mu - p[5]), 0).max() for a, _, p in ok])
    return (
        f"; vs unblocked: cost {np.median(inc):+.2f} % median ({inc.min():+.2f}..{inc.max():+.2f}"
        f" %), max |d mu| {dmu * 1e3:.1f} mm, max |d eta| {deta * 1e3:.1f} mm, CoP outside the "
        f"per-sample polygon in {np.mean(viol > 1e-4) * 100:.0f} % of plans "
        f"(max {viol.max() * 1e3:.1f} mm)"
    )


def bench_lip(quick: bool) -> tuple[list[Timing], dict]:
    mpc = LIPMPC()
    cfg = mpc.config
    gait = PeriodicLipGait()
    h = np.array([0.13, 0.05])
    steps = 40 if quick else 200
    times, cpu, its, problems = [], [], [], []
    for i in range(steps):
        t0 = 0.2 + i * cfg.dt
        c0, v0, f0 = gait.evaluate(np.array([t0]))
        tt = t0 + cfg.dt * np.arange(1, cfg.N + 1)
        r_com, _, _ = gait.evaluate(tt)
        _, _, foot = gait.evaluate(tt - cfg.dt)
        a = f0[0]
        x0 = np.r_[c0[0] - a + [0.003, -0.002], v0[0]]
        args = (x0, r_com - a, foot - a, foot - a - h, foot - a + h)
        problems.append(args)
        c0, s = time.thread_time(), time.perf_counter()
        sol = mpc.solve(*args, shift=1)
        times.append((time.perf_counter() - s) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
        its.append(sol.qp.iterations)
    rows = [summarize("LIP-MPC step N=300", "ours OSQP sparse", f"{mpc.size}", np.array(times[5:]))]
    naive = []
    for args in problems[: (5 if quick else 20)]:
        s = time.perf_counter()
        LIPMPC(cfg).solve(*args)  # set up from scratch, cold start
        naive.append((time.perf_counter() - s) * 1e3)
    rows.append(
        summarize("LIP-MPC step N=300", "naive setup every step", f"{mpc.size}", np.array(naive))
    )
    note = f"iters median {np.median(its):.0f} max {max(its)}; " + _cpu_note(np.array(cpu[5:]))
    return rows, {"LIP": note}


def main(quick: bool = False, quiet: bool = False) -> dict:
    """Runs all core benchmarks; prints tables unless quiet; returns the figures."""
    out: dict = {}
    for title, fn in [
        ("G fit", bench_fit),
        ("Online update of one sample", bench_online),
        ("DDPC step (q, bounds, solve, unpack)", bench_ddpc),
        ("LIP-MPC step", bench_lip),
    ]:
        rows, extra = fn(quick)
        if not quiet:
            print_table(title, rows, extra)
        out[title] = {"rows": [r.as_dict() for r in rows], "notes": extra}
    # The predictor family: fit time of each (the default is the G fit above) and how much
    # the bias-correcting ones beat pinv on noisy closed-loop data (bench_predictors).
    from tests.bench import bench_predictors

    out["predictors"] = bench_predictors.main(quick, quiet)
    return out


if __name__ == "__main__":
    main()
