"""E-STOP and Stop clicked in chromium on the real stack: click to the device's own report of
the effect, with nothing else running and during each long action (a collection walk, a G
rebuild, a profile switch), side by side with the naive path (the old console: E-STOP and
stop taken through the one action lock, so they wait for the long action).

Effect: E-STOP, the latched bit in the device's state stream; Stop, its mode leaving
walking (Stop during a profile switch has no effect to see: the device stands). Each sample
is one click (:mod:`tests.browser.latch`). Needs Debian chromium; takes minutes (``--quick``:
3 samples per case).
"""

from __future__ import annotations

import random
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from tests.bench.common import load_average, print_table, summarize

CASES = ("walking", "collection", "G rebuild", "profile switch")
NAIVE_CLICK_S = 120.0
"""How long a click on the old path may wait for its action's lock before it counts as no
effect (inf) [s]: bounded, so the benchmark always ends with its table."""


def _stack(data: Path):
    from console.app import ConsoleApp, ConsoleConfig
    from console.latency import freeze_heap
    from console.session import ConsoleSession
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=data, episode_s=10.0))  # the console's timeout
    s = ConsoleSession(be)
    app = ConsoleApp(s, ConsoleConfig(port=18760, view_hz=20.0, panel_hz=2.0))
    freeze_heap()
    return be, s, app


def _naive(s) -> None:
    """The old console's path: E-STOP and stop wait for the action lock."""
    be = s.backend
    s.estop = lambda: s._do("e-stop", be.estop, lambda _: "E-STOP pressed (latched)")
    s.stop_walk = lambda: s._do("stop", be.stop_walk, lambda _: "stop requested")


class Bench:
    """Starts each long action through the session (the call its button makes: tab switches
    in software-rendered chromium take minutes on a loaded machine) and clicks E-STOP or
    Stop on the page, whose tab Walk stays open."""

    def __init__(self, page, be, s):
        self.page, self.be, self.s = page, be, s
        self.falls = 0
        self.notes: list[str] = []
        """Waits that timed out (and were recovered from)."""
        self._worker: threading.Thread | None = None
        self._again = threading.Event()
        """Set while a repeated action (G rebuilds) must go on."""

    def wait(self, cond, what, timeout=300.0):
        from tests.browser.harness import wait_for

        wait_for(cond, what, timeout)

    def reset(self):
        be, s = self.be, self.s
        self._again.clear()
        if self._worker is not None:
            self._worker.join(600.0)
        if be.latest_state().mode == "walking":  # the click had no effect: stop it here
            self.notes.append("a click had no effect: E-STOP sent by the bench")
            be.estop()
        self.wait(lambda: be.latest_state().mode in ("standing", "idle", "fallen"),
                  "a stand")  # fmt: skip (estop: its stop still runs, a reset is refused)
        if be.latest_state().mode == "fallen":
            self.falls += 1  # a starved sim can fall in the controlled stop: counted, reset
        self.wait(lambda: not s.busy and not be.collect_progress().running, "the action's end")
        assert s.reset_faults().ok
        self.wait(lambda: not be.latest_state().faults, "faults reset")

    def _repeat(self, fn, again: bool = False) -> None:
        """Runs ``fn`` in a thread, as a button's callback does: once, or (``again``) one
        after the other until :meth:`reset` (a G rebuild on a quiet machine takes well under a
        second: only a run of them is sure to be under way at the click)."""
        def run():
            fn()
            while self._again.is_set():
                fn()

        if again:
            self._again.set()
        self._worker = threading.Thread(target=run, daemon=True)
        self._worker.start()

    def _started(self, what: str) -> bool:
        """Whether the action ``what`` is running now or has already ended (a rebuild on an
        idle machine can end within milliseconds: then the click times something else)."""
        done = self._worker is not None and not self._worker.is_alive()
        return self.s.busy == what or done

    def start(self, case: str, button: str) -> bool:
        """Starts the long action of ``case``; False when it cannot be timed for ``button``."""
        be, s = self.be, self.s
        if case == "profile switch" and button != "E-STOP":
            return False  # the device stands: a stop has nothing to show
        if case != "profile switch":
            assert s.start_walk(0.12, 1.0).ok if case != "collection" else True
        if case == "collection":
            assert s.start_collect([0.12]).ok
            self.wait(lambda: be.latest_state().mode == "walking", "the collection walk")
        elif case == "G rebuild":
            ids = [d.id for d in be.datasets()]
            self._repeat(lambda: s.fit_model(ids), again=True)
            self.wait(lambda: self._started("G rebuild"), "the rebuild")
        elif case == "profile switch":
            def switch():
                names = [p for p in be.profiles() if p != be.active_profile().name]
                s.apply_profile(random.choice(names), 0.0)

            self._repeat(switch, again=True)  # one switch may end before the click
            self.wait(lambda: self._started("profile change"), "the profile switch")
            time.sleep(random.uniform(0.0, 0.5))
        return True

    def sample(self, case: str, button: str, timeout: float):
        """One timed click; None when ``case`` cannot be timed for ``button``, (inf, False)
        when a wait of the case timed out (noted and recovered from, never a hang)."""
        try:
            return self._sample(case, button, timeout)
        except AssertionError as exc:  # a wait_for timed out: note it, recover, go on
            self.notes.append(f"{button} during {case}: {exc}")
            print(f"  {button} during {case}: {exc}; recovering", flush=True)
            try:
                self.s.backend.estop()
                self.reset()
            except AssertionError as again:
                self.notes.append(f"  recovery failed: {again}")
                raise
            return float("inf"), False

    def _sample(self, case: str, button: str, timeout: float):
        from tests.browser.latch import estopped, not_walking, timed_click

        if not self.start(case, button):
            return None
        effect = estopped if button == "E-STOP" else not_walking
        during = self.s.busy
        latch = timed_click(self.page, self.be, None, effect, button, during, timeout)
        # in the action: it ran at the click and still runs (a click in between two rebuilds
        # or switches counts as not in the action)
        held = bool(during) and self.s.busy == during if case in ("G rebuild", "profile switch") \
            else True
        self.reset()
        print(f"  {button} during {case}: {latch.latency_s * 1e3:.1f} ms (in the action: "
              f"{held}; load {load_average()})", flush=True)  # fmt: skip
        return latch.latency_s * 1e3, held


def main(quick: bool = False, quiet: bool = False) -> dict:
    from tests.browser.harness import browser_page

    random.seed(0)
    n = 3 if quick else 8
    rows, out = [], {"load average at start": load_average()}
    with tempfile.TemporaryDirectory() as d:
        be, s, app = _stack(Path(d))
        try:
            with browser_page(app.url, 1100, 760, timeout_s=300) as page:
                page.get_by_role("button", name="E-STOP").wait_for()
                from tests.browser.latch import install_stamp

                install_stamp(page)
                b = Bench(page, be, s)
                b.wait(lambda: be.latest_state() is not None, "the first state")
                if be.latest_state().faults:  # latched while booting (counted below)
                    out["faults latched at boot"] = str(be.latest_state().faults)
                    b.reset()
                res = s.start_collect([0.12, 0.15])  # rebuild data: one walk holds 378 < T=400
                assert res.ok, res.message
                b.wait(lambda: not be.collect_progress().running, "the collection", 900.0)
                for impl in ("ours", "naive (one lock)"):
                    if impl != "ours":
                        _naive(s)
                    for case in CASES:
                        if impl != "ours" and case in ("walking", "collection"):
                            continue  # no lock is held: the same path as ours
                        for button in ("E-STOP", "Stop walking"):
                            got = [b.sample(case, button,
                                            5.0 if impl == "ours" else NAIVE_CLICK_S)
                                   for _ in range(n)]  # fmt: skip
                            got = [g for g in got if g is not None]
                            if not got:
                                continue
                            ms = np.array([g[0] for g in got])
                            size = f"{sum(g[1] for g in got)}/{len(got)} in the action"
                            rows.append(summarize(f"{button} during {case}", impl, size, ms))
            out["falls in a controlled stop (reset)"] = str(b.falls)
            out["waits timed out (recovered)"] = "; ".join(b.notes) or "none"
            dev = be.client.status("device")
            info = dev.info if dev is not None else {}
            out["planner heartbeat max gap [ms]"] = info.get("planner_hb_max_gap_ms", "?")
            lost = dev.counters.get("planner_lost", 0) if dev is not None else "?"
            out["PLANNER_LOST latched by itself"] = str(lost)
        finally:
            app.close()
            be.close()
    out["load average at end"] = load_average()
    if not quiet:
        print_table("Click to the device's report (chromium, real stack)", rows,
                    {k: str(v) for k, v in out.items() if not isinstance(v, dict)})  # fmt: skip
    for r in rows:
        out[f"{r.case} [{r.impl}]"] = r.as_dict()
    return out


if __name__ == "__main__":
    main()
