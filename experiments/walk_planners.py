"""``ddpc walk --controller NAME``: the planner options and planners for :mod:`ddpc.cmd_walk`.

DDPC takes its G from ``--g-file`` (a ``ddpc fit`` snapshot), or collects on the fly on the
run's plant (``--collect``: 0.10/0.12/0.15 m walks, then the fit of ``--T --t-ini
--horizon --dt``), or learns it online (``--online``). The hook's QP statistics are added to
the walk's JSON (``qp_solve_ms_median``, ``qp_solve_ms_p99``, ``qp_failures``...).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

from core.errors import ConfigError
from core.reference import PERIODIC_FROM_STEP


def add_walk_arguments(p: argparse.ArgumentParser) -> None:
    """Planner options (added once even when several controllers share this module)."""
    if any("--g-file" in a.option_strings for a in p._actions):
        return
    g = p.add_argument_group("planner (lip, ddpc)")
    g.add_argument("--g-file", default=None, help="DDPC: G snapshot from `ddpc fit`")
    g.add_argument("--collect", action="store_true",
                   help="DDPC: collect on this plant and fit G before walking")
    g.add_argument("--online", action="store_true",
                   help="DDPC: learn G online (first 5 s collected, T=250, rebuilt every 1.5 s)")
    g.add_argument("--T", type=int, default=400, help="DDPC with --collect: data samples")
    g.add_argument("--t-ini", type=int, default=10, help="DDPC with --collect: T_ini")
    g.add_argument("--horizon", type=int, default=20, help="DDPC with --collect: N")
    g.add_argument("--dt", type=float, default=0.02, help="DDPC with --collect: dt [s]")
    g.add_argument("--plan-from-step", type=int, default=PERIODIC_FROM_STEP,
                   help="plan from this many touchdowns on (before: the nominal gait)")


def make_planner(args: argparse.Namespace, exo: Any):
    """The planner ``args.controller`` for ``exo`` (its ``stats`` go into the JSON).

    Raises:
        ConfigError: A negative ``--plan-from-step``, or a missing or doubled G source.
    """
    if args.plan_from_step < 0:
        raise ConfigError(f"--plan-from-step must be >= 0 touchdowns, got {args.plan_from_step}")
    from core import planners
    from core.ddpc_hook import OnlineSpec
    from sim.gait_library import nominal_gait

    gait = nominal_gait(exo.controller_model, exo.gait.step_length, exo.gait.duration).reference
    spec = planners.PlannerSpec(gait=gait, active_from_step=args.plan_from_step)
    if not planners.kind(args.controller).needs_model:
        return planners.build(args.controller, spec)
    if args.online:
        return planners.build(args.controller, replace(spec, online=OnlineSpec()))
    model, dt = _model(args, exo)
    hp = planners.hyper_for(model.t_ini, model.horizon, dt, model.samples)
    return planners.build(args.controller, replace(spec, hyper=hp, model=model))


def _model(args: argparse.Namespace, exo: Any):
    if args.g_file and args.collect:
        raise ConfigError("give either --g-file or --collect, not both")
    if args.g_file:
        from store.folder import DataStore

        snap = DataStore().load_snapshot(args.g_file)
        return snap.model, snap.spec.dt
    if not args.collect:
        raise ConfigError("DDPC needs a G: pass --g-file FILE (from `ddpc fit`), --collect "
                          "or --online")
    from store.fitting import FitSpec
    from store.pipeline import collect_and_fit

    spec = FitSpec(T=args.T, t_ini=args.t_ini, N=args.horizon, dt=args.dt)
    rep = collect_and_fit(exo.model.profile, spec, randomization=exo.model.randomization,
                          plant_options=exo.plant_options, controller_model=exo.controller_model)
    return rep.model, spec.dt
