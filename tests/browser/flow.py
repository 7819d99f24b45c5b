"""The operator flow the browser tests drive, checked on the controller side at each step."""

from __future__ import annotations

from console.backend import Backend
from core.types import Fault
from tests.browser.harness import shot, wait_for


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def field(page, label: str):
    """The input next to a GUI label (Viser's text inputs lack a label association)."""
    return page.locator(
        f"xpath=//label[normalize-space()='{label}']/ancestor::div[.//input][1]//input"
    )


def set_text(page, label: str, value: str) -> None:
    box = field(page, label).first
    box.fill(value)
    box.press("Enter")


def set_walks(page, lengths: tuple[float, ...]) -> None:
    """The collection walks' step lengths (tab Data; the unused ones 0)."""
    for i in range(3):
        set_number(
            page, f"Walk {i + 1} step length [m]", f"{lengths[i] if i < len(lengths) else 0}"
        )


def set_number(page, label: str, value: str) -> None:
    """A number field, found by its label (linked to the input)."""
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Enter")


def operator_flow(
    page,
    be: Backend,
    profile: str,
    prefix: str,
    timeout: float = 60.0,
    steps: int = 2,
    allow_fall: bool = False,
) -> None:
    """Profile -> collect -> rebuild G -> accept -> bad N -> new N (its G shown, accepted)
    -> DDPC walk -> e-stop.

    ``allow_fall``: the e-stop may find the device fallen (the walking controller's failure,
    latched as FALL and counted by the session metrics) instead of standing.
    On a failure the page is saved as ``<prefix>-failure.png`` before the error propagates.
    """
    try:
        _flow(page, be, profile, prefix, timeout, steps, allow_fall)
    except BaseException:
        shot(page, f"{prefix}-failure")
        raise


UNLABELLED_JS = """() => [...document.querySelectorAll('input, textarea')]
    .filter(e => e.type !== 'hidden' && e.offsetParent !== null && e.labels.length === 0
                 && !e.getAttribute('aria-label'))
    .map(e => (e.closest('div') || e).outerHTML.slice(0, 120))"""
"""The visible inputs no <label> points at (Playwright's get_by_label cannot find them)."""


def unlabelled_inputs(page, tabs=("Walk", "Profile", "Data", "Model", "Tuning")) -> list[str]:
    """Opens each tab and lists its visible inputs without a linked label."""
    found: list[str] = []
    for tab in tabs:
        open_tab(page, tab)
        page.wait_for_timeout(300)
        found += [f"{tab}: {html}" for html in page.evaluate(UNLABELLED_JS)]
    return found


def _ddpc_plan_seen(be: Backend, seen: list) -> bool:
    plan = be.latest_plan()
    if plan is not None:
        seen.append(plan.source)
    return "ddpc" in seen


def _flow(
    page, be: Backend, profile: str, prefix: str, timeout: float, steps: int, allow_fall: bool
) -> None:
    page.get_by_role("button", name="E-STOP").wait_for(timeout=180000)
    shot(page, f"{prefix}-0-start")
    assert not unlabelled_inputs(page), "fields whose label is not linked to their input"

    open_tab(page, "Profile")
    page.get_by_label("Profile", exact=True).click()
    page.get_by_role("option", name=profile, exact=True).click()
    page.get_by_role("button", name="Apply profile").click()
    page.get_by_role("button", name="Confirm profile change").click()
    wait_for(lambda: be.active_profile().name == profile, f"profile {profile} applied")

    open_tab(page, "Data")
    set_walks(page, (0.10, 0.15))
    page.get_by_role("button", name="Run data collection").click()
    wait_for(lambda: be.collect_progress().total == 2, "the collection to start")
    wait_for(lambda: not be.collect_progress().running, "the collection to end", timeout)
    assert not be.collect_progress().failed, be.collect_progress().message
    assert len(be.datasets()) >= 2
    page.get_by_text(be.datasets()[-1].id).first.wait_for(timeout=60000)
    shot(page, f"{prefix}-1-collected")

    open_tab(page, "Model")
    page.get_by_role("button", name="Rebuild G").click()
    wait_for(lambda: len(be.models()) >= 1, "a candidate G")
    page.get_by_text("Candidate (not running until accepted):").wait_for(timeout=60000)
    page.get_by_role("button", name="Accept G").click()
    wait_for(lambda: any(m.active for m in be.models()), "G accepted")
    assert [m.id for m in be.models() if m.active] == [be.models()[-1].id]
    assert be.planner_status().model_id == "", "the nominal planner reports a G in force"
    shot(page, f"{prefix}-2-model")

    open_tab(page, "Tuning")
    before = be.hyper()
    set_number(page, "N [samples]", "-3")
    page.get_by_role("button", name="Apply hyperparameters").click()
    page.get_by_text("N must be").first.wait_for(timeout=60000)
    assert be.hyper() == before, "an invalid N changed the planner"
    shot(page, f"{prefix}-3-invalid-N")
    n_new = int(before["N"]) + 5
    g_old = be.planner_status().model_id
    set_number(page, "N [samples]", str(n_new))
    page.get_by_role("button", name="Apply hyperparameters").click()
    page.get_by_text("needs a new G").first.wait_for(timeout=timeout * 1000)
    assert be.hyper()["N"] == before["N"], "N changed before its new G was accepted"
    cand = be.candidate()
    assert cand is not None and (n_new, before["T"]) == (cand.N, cand.T)
    open_tab(page, "Model")
    page.get_by_text(f"Candidate (not running until accepted): {cand.id}").wait_for()
    shot(page, f"{prefix}-3-new-G-for-N")
    assert be.planner_status().model_id == g_old  # nothing swapped before the accept
    page.get_by_role("button", name="Accept G").click()
    wait_for(lambda: be.hyper()["N"] == n_new, f"N={n_new} applied with its G", timeout)
    open_tab(page, "Tuning")
    page.get_by_label("Controller", exact=True).click()
    page.get_by_role("option", name="ddpc", exact=True).click()
    wait_for(lambda: be.planner_status().controller == "ddpc", "DDPC selected")
    wait_for(lambda: be.planner_status().model_id == cand.id, "DDPC on the G accepted for N")

    open_tab(page, "Walk")
    modes: set[str] = set()
    page.get_by_role("button", name="Start walking").click()
    moved = {"walking", "fallen"} if allow_fall else {"walking"}
    wait_for(lambda: modes.add(be.latest_state().mode) or bool(modes & moved), "walking")
    seen: list[str] = []
    wait_for(lambda: _ddpc_plan_seen(be, seen), "a DDPC plan on the bridge", timeout)
    step0 = be.latest_state().step_index
    wait_for(lambda: be.latest_state().step_index >= step0 + steps, f"{steps} steps", timeout)
    assert be.planner_status().controller == "ddpc"
    shot(page, f"{prefix}-4-ddpc-walking")

    page.get_by_role("button", name="E-STOP").click()
    wait_for(lambda: be.latest_state().faults & Fault.ESTOP, "e-stop latched")
    stood = ("standing", "fallen") if allow_fall else ("standing",)  # estop: still stopping
    wait_for(lambda: be.latest_state().mode in stood, "stopped to a stand", timeout)
    # "Latched: ESTOP (...)", or "Latched: FALL (...); ESTOP (...)" after an allowed fall
    page.get_by_text("ESTOP (the E-STOP was pressed)").first.wait_for(timeout=60000)
    page.get_by_role("button", name="Start walking").click()
    page.get_by_text("ESTOP latched: press Reset faults first").first.wait_for(timeout=60000)
    assert be.latest_state().faults & Fault.ESTOP, "the e-stop did not stay latched"
    shot(page, f"{prefix}-5-estop")
