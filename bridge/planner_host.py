"""The console's planner node: a planner process configured over the bridge.

``python -m bridge.planner_host --port P`` runs :class:`bridge.planner_node.PlannerNode` on a
:class:`ConfigurablePlanner`. The console sends one setting kind, ``apply``, through
:meth:`bridge.client.BridgeClient.configure_planner` with the whole planner description
(controller, hyperparameters, G snapshot, profile, step length), every part by name or by
content, never as a path of the console's machine (the G snapshot's bytes travel in the
setting's ``blob``, a user profile as its TOML text): it is validated at once
(a refusal is acknowledged with the reason and changes nothing), then the planner is built
off the planning thread and swapped in between two planning cycles, so control never waits.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import msgspec

from bridge import schema as wire
from bridge.planner_factory import default_factory
from bridge.planner_switch import SwitchingPlanner
from core import planners
from core.errors import ConfigError, DdpcError
from core.hyper import Hyperparameters
from core.hyper_fields import apply_changes, flat_hyper, hyper_digest
from core.model import DataDrivenModel
from sim.profile import UserProfile, list_profiles, load_profile, profile_from_dict

log = logging.getLogger("bridge.planner_host")


def encode_hyper(h: Hyperparameters) -> dict[str, Any]:
    """The console's hyperparameter fields as bridge config values (inf as a string)."""
    out: dict[str, Any] = {}
    for key, value in flat_hyper(h).items():
        if isinstance(value, tuple):
            out[key] = [x if math.isfinite(x) else repr(x) for x in value]
        else:
            out[key] = value
    return out


def decode_hyper(args: Mapping[str, Any]) -> Hyperparameters:
    """Hyperparameters from :func:`encode_hyper` values (ConfigError names a bad field)."""
    changes: dict[str, Any] = {}
    for key, value in args.items():
        if isinstance(value, list):
            try:
                value = tuple(float(x) for x in value)
            except ValueError as exc:
                raise ConfigError(f"{key} must be numbers, got {value}", field=key) from exc
        changes[key] = value
    return apply_changes(Hyperparameters(), changes)


@dataclass(frozen=True)
class PlannerSpec:
    """Everything a planner is built from."""

    controller: str
    """A planner registry name (:func:`core.planners.names`)."""
    hyper: Hyperparameters
    """DDPC hyperparameters."""
    model: DataDrivenModel | None
    """G (ddpc only)."""
    model_id: str
    """Name of the G snapshot ("" for none)."""
    profile: UserProfile
    """Whose nominal gait."""
    step_length: float
    """Step length of the nominal gait [m]."""
    seq: int = 0
    """Sequence number of the request (echoed in the planner's status) [-]."""


SETTING_KINDS = ("apply",)
"""The setting kinds this planner takes (docs/device-interface.md lists the same)."""
HYPER_KEYS = frozenset(flat_hyper(Hyperparameters()))
"""Argument names that are hyperparameters."""


def parse_apply(args: Mapping[str, Any]) -> PlannerSpec:
    """Validates an ``apply`` setting (raises ConfigError/DataError naming what is wrong)."""
    known = HYPER_KEYS | {"controller", "model_bytes", "model_id", "profile", "profile_toml",
                          "step_length", "seq"}  # fmt: skip
    if "model" in args:
        raise ConfigError("G travels by content (the snapshot's bytes as the setting's blob), "
                          "never as a file path", field="model")  # fmt: skip
    unknown = sorted(set(args) - known)
    if unknown:
        raise ConfigError(f"unknown planner setting(s) {unknown}")
    controller = str(args.get("controller", "nominal"))
    kind = planners.kind(controller)  # ConfigError naming the registered ones
    seq = args.get("seq", 0)
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        raise ConfigError(f"seq must be an integer >= 0, got {seq!r}", field="seq")
    hyper = decode_hyper({k: v for k, v in args.items() if k in HYPER_KEYS})
    model, blob = None, args.get("model_bytes", b"")
    if kind.needs_model:
        if not isinstance(blob, bytes) or not blob:
            raise ConfigError(f"{controller} needs an accepted G: collect data and rebuild G "
                              "first")
        from store.folder import snapshot_from_bytes  # imported at start-up by main()

        model = snapshot_from_bytes(blob).model
        if (model.t_ini, model.horizon) != (hyper.t_ini, hyper.N):
            raise ConfigError(
                f"G has T_ini={model.t_ini}, N={model.horizon} but the hyperparameters say "
                f"T_ini={hyper.t_ini}, N={hyper.N}; rebuild G for them"
            )
    length = float(args.get("step_length", 0.12))
    if not 0.0 < length <= 0.25:
        raise ConfigError(f"step length must lie in (0, 0.25] m, got {length}")
    profile = _profile(args)
    model_id = str(args.get("model_id", ""))
    return PlannerSpec(controller, hyper, model, model_id, profile, length, seq)


def _profile(args: Mapping[str, Any]) -> UserProfile:
    """A shipped profile by name (``profile``) or a user profile by content (``profile_toml``,
    its TOML text); never a path."""
    text = args.get("profile_toml")
    if text is not None:
        import tomllib

        if not isinstance(text, str):
            raise ConfigError("profile_toml must be the profile's TOML text", field="profile")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"the profile is not valid TOML: {exc}", field="profile") from exc
        return profile_from_dict(data, source="console")
    name = str(args.get("profile", "default"))
    if name not in list_profiles():
        raise ConfigError(f"unknown profile {name[:64]!r} (a shipped name: "
                          f"{', '.join(list_profiles())}; a user profile travels as "
                          "profile_toml)", field="profile")  # fmt: skip
    return load_profile(name)


class ConfigurablePlanner(SwitchingPlanner):
    """A :class:`SwitchingPlanner` that takes ``apply`` settings from the bridge and reports
    what is in force (:meth:`config_report`, published in the planner node's status)."""

    def __init__(self, factory=default_factory) -> None:
        self._factory = factory
        self._build_lock = threading.Lock()
        self._report_lock = threading.Lock()
        self._latest = 0
        nominal = factory("nominal", Hyperparameters(), None, load_profile("default"), 0.12)
        super().__init__(nominal)
        self._report = wire.PlannerConfigWire(
            0, "applied", "nominal", "", hyper_digest(Hyperparameters())
        )

    @property
    def last_error(self) -> str:
        """Why the last build failed ("" when it did not)."""
        return self._report.error

    def config_report(self) -> wire.PlannerConfigWire:
        """The last request taken, its state, and the configuration in force."""
        with self._report_lock:
            return self._report

    @property
    def model_id(self) -> str:
        """The G snapshot of the planner in use (status display)."""
        return str(getattr(self.current, "model_id", ""))

    def configure(self, kind: str, **args: Any) -> str:
        """Validates now, builds in the background, swaps between planning cycles."""
        if kind not in SETTING_KINDS:
            raise ConfigError(f"unknown planner setting kind {kind!r}; the console sends 'apply'")
        spec = parse_apply(args)
        with self._report_lock:
            self._latest = spec.seq
            self._report = msgspec.structs.replace(
                self._report, seq=spec.seq, state="building", error=""
            )
        threading.Thread(target=self._build, args=(spec,), daemon=True).start()
        return f"accepted: {spec.controller} planner being built (configuration {spec.seq})"

    def _build(self, spec: PlannerSpec) -> None:
        with self._build_lock:  # one build at a time; the last request wins by order
            if spec.seq != self._latest:
                return  # a newer request came meanwhile: build that one only
            try:
                planner = self._factory(
                    spec.controller, spec.hyper, spec.model, spec.profile, spec.step_length
                )
                if spec.model_id and hasattr(planner, "model_id"):
                    planner.model_id = spec.model_id
            except Exception as exc:  # reported, never a silent "building" forever
                msg = exc.message if isinstance(exc, DdpcError) else f"{type(exc).__name__}: {exc}"
                log.error("planner build %d failed: %s", spec.seq, msg)
                self._finish(spec.seq, state="failed", error=msg)
                return
            if spec.seq != self._latest:  # superseded while building: not swapped in
                _close(planner)
                return
            old = self.current
            self.swap(planner)
            self._finish(
                spec.seq, state="applied", controller=spec.controller, model_id=spec.model_id,
                digest=hyper_digest(spec.hyper), error="",
            )  # fmt: skip
            _close(old)

    def _finish(self, seq: int, **changes: Any) -> None:
        with self._report_lock:
            if seq == self._latest:
                self._report = msgspec.structs.replace(self._report, **changes)


def _close(planner: Any) -> None:
    close = getattr(planner, "close", None)
    if close is not None:
        close()


def main(argv: list[str] | None = None) -> int:
    """Runs the planner node until SIGTERM/SIGINT."""
    from bridge.cli_support import freeze_heap, stop_on_signals
    from bridge.credentials import CertificateFolder
    from bridge.planner_node import PlannerNode, PlannerNodeConfig
    from bridge.session import SessionConfig, loopback, open_session

    p = argparse.ArgumentParser(prog="python -m bridge.planner_host")
    p.add_argument("--port", type=int, required=True, help="loopback port to listen on")
    p.add_argument("--sim-port", type=int, required=True, help="the device node's port")
    p.add_argument("--device-id", default="exo1")
    p.add_argument("--tls-dir", required=True, help="credentials folder (planner identity)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    stop = stop_on_signals()
    ident = CertificateFolder(args.tls_dir).identity("planner", create=False)
    # Imported now, not in the first swap: imports hold the GIL the heartbeat needs.
    import bridge.planner_adapter  # noqa: F401
    import experiments.controllers  # noqa: F401
    import store.folder  # noqa: F401
    from bridge.planner_factory import GAITS

    default = load_profile("default")
    threading.Thread(target=GAITS.reference, args=(default, 0.12), daemon=True).start()

    planner = ConfigurablePlanner()
    cfg = SessionConfig(
        listen=(loopback(args.port, ident),),
        connect=(loopback(args.sim_port, ident),),
        identity=ident,
    )
    with open_session(cfg, wait=10.0) as session:
        node = PlannerNode(session, planner, PlannerNodeConfig(args.device_id))
        sys.setswitchinterval(0.0005)  # Zenoh callbacks get the GIL within 0.5 ms
        freeze_heap(50_000)  # full collections held the GIL for seconds when loaded: lost beats
        node.start()
        print(f"planner host for {args.device_id} up (boot {node.boot})", file=sys.stderr)
        try:
            while not stop.wait(0.05):
                pass
        finally:
            GAITS.close()  # first: the worker holds nothing, and the console waits for it
            node.stop()
    from bridge.cli_support import exit_now

    exit_now(0)  # closed; the interpreter's teardown of the planners would take seconds
    return 0


if __name__ == "__main__":
    sys.exit(main())
