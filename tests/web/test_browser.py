"""A person's trial in a real headless Chromium: consent, key presses, the episode in the store.

The test watches the streamed state the page exposes (``window.__state``) to know when to let go
of a key, as a person watches the screen, instead of sleeping for fixed times.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from taskgames.record.store import EpisodeStore
from taskgames.sim.kitchen import CONTAINER_POS, MAKER_POS
from taskgames.timeline import Timeline
from taskgames.web.person import MOVE_SPEED, TILT_SPEED
from taskgames.web.server import find_three

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
GRASP_Z = CONTAINER_POS[2] + 0.045
WAIT = 240_000  # ms; the simulation may run slower than real time on a loaded machine
X, Y, Z = 0, 1, 2


def _wait(page, cond: str, polling: int = 20) -> None:
    """Wait for a JS condition on the page; on timeout fail with what the page showed."""
    try:
        page.wait_for_function(cond, polling=polling, timeout=WAIT)
    except Exception as exc:
        state = page.evaluate("JSON.stringify({...window.__state, instructions: undefined})")
        raise AssertionError(f"timed out waiting for {cond}; page state: {state}") from exc


KEYS = {X: ("KeyD", "KeyA"), Y: ("KeyW", "KeyS"), Z: ("KeyR", "KeyF")}
"""Keys that move the hand's target towards +axis and -axis (with the view along +y)."""


def _value(page, js: str) -> float:
    """A value of the page's state once the simulation has every input sent so far."""
    _wait(page, "window.__state.ack >= window.__state.sent", polling=15)
    return page.evaluate(js)


def _steer(page, js: str, goal: float, keys: tuple[str, str], speed: float, tol: float,
           far: float, careful: bool = False) -> None:
    """Bring the state value ``js`` within ``tol`` of ``goal`` by holding the key that moves it
    up (``keys[0]``) or down for as long as the distance takes, short of it, and again for what
    is left: at ``speed`` while farther than ``far``, with Shift (a quarter of it) from there
    (``careful``: with Shift all the way).

    Why timed holds and not "hold until the page shows the goal": the page shows the state one
    round trip late (p95 300-570 ms on a loaded CI machine: 19 mm even at Shift speed, 40° of
    tilt at full speed), while the length of a hold reaches the simulation intact, since
    key-down and key-up travel the same way; aiming short leaves only the round trip's jitter
    to overshoot. A hold is timed in simulated seconds (the page's ``simTime``): on a starved
    machine the simulation runs slower than the wall clock (seen: 12 %).
    """
    shortest, tries = 0.12, []  # simulated s; see below
    for _ in range(40):
        now = _value(page, js)
        if tries and abs(now - tries[-1][0]) < 1e-9:
            # Nothing moved: key-down and key-up were applied in the same simulation step.
            # Hold longer next time, until something moves.
            shortest = min(2 * shortest, 1.0)
        elif tries:
            shortest = 0.12
        err = goal - now
        if abs(err) <= tol:
            return
        fast = not careful and abs(err) > far
        rate = speed * (1.0 if fast else 0.25)
        go = abs(err) - 2 * far / 3 if fast else abs(err) - tol / 2
        key = keys[0] if err > 0 else keys[1]
        held = [key] if fast else ["Shift", key]
        # At least 0.12 s, so that key-down and key-up reach different simulation steps (at
        # Shift speed that is 7.5 mm or 2.1°, within the tolerances used here).
        hold = max(shortest, 0.8 * go / rate)
        tries.append((now, hold))
        t0 = page.evaluate("window.__state.simTime")
        for k in held:
            page.keyboard.down(k)
        try:
            page.wait_for_function(f"window.__state.simTime >= {t0 + hold}", polling=10,
                                   timeout=WAIT)
        finally:
            for k in reversed(held):
                page.keyboard.up(k)
    raise AssertionError(f"could not bring {js} to {goal}; (value, hold s) of each try: "
                         f"{[(round(v, 4), round(t, 3)) for v, t in tries]}")


def _move(page, axis: int, goal: float, tol: float = 0.012, careful: bool = False) -> None:
    """The hand's target to ``goal`` on ``axis`` (``careful``: with Shift all the way, as a
    person moves a hand next to a mug)."""
    _steer(page, f"window.__state.target[{axis}]", goal, KEYS[axis], MOVE_SPEED, tol,
           far=0.06, careful=careful)


def _tilt(page, goal: float, tol: float = 4.0) -> None:
    """The container's tilt to ``goal`` degrees (T tilts it forward, G back)."""
    _steer(page, "window.__state.tilt", goal, ("KeyT", "KeyG"), TILT_SPEED, tol, far=30.0)


def _settled(page, tol: float = 0.006) -> None:
    """Wait for the hand to catch up with its target."""
    _wait(page, "Math.hypot(...window.__state.hand.map((h, i) => h - window.__state.target[i]))"
                f" < {tol}")


def test_a_person_pours_in_the_browser(start_server, tmp_path):
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing; `make browser-deps` installs Debian's chromium")
    assert find_three() is not None, "three.js is missing: run `npm ci` in the repository root"
    from playwright.sync_api import sync_playwright

    srv = start_server(n_trials=1, seed=3)
    shots = Path(os.environ.get("TASKGAMES_SHOTS", tmp_path))
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 640, "height": 420})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(srv.url + "/?low")  # no shadows: software WebGL on a small CI machine
            page.wait_for_function("window.__state && window.__state.phase === 'consent'",
                                   timeout=WAIT)
            assert page.is_visible("#consent") and "anonymous" in page.inner_text("#consent")
            page.click("#accept")
            page.wait_for_function("window.__state.phase === 'playing' && "
                                   "window.__state.frames > 2", timeout=WAIT)
            assert page.evaluate("window.__state.webgl"), "WebGL is off in this Chromium"
            assert "Grasp the mug" in page.inner_text("#steps li.current")
            # Look straight along +y so W moves away from the viewer along +y, D along +x.
            page.evaluate("window.__orbit.az = -Math.PI / 2")

            # Grasp: down to the mug's grasp height behind it, forward around it, close.
            # Careful: a late key-up on a loaded machine let a fast hand land on the mug and
            # push it 5 cm away (seen in two full runs, the second in CI at stop 24).
            _move(page, Z, GRASP_Z, tol=0.006, careful=True)
            mug_y = page.evaluate("window.__state.container[1]")  # where it stands now
            _move(page, Y, mug_y - 0.003, tol=0.005, careful=True)
            _settled(page)
            page.keyboard.press("Space")
            _wait(page, "window.__state.holding")
            # Lift, carry over the maker (the opening will swing over its middle on tilting).
            _move(page, Z, GRASP_Z + 0.17)
            _move(page, X, MAKER_POS[0])
            _move(page, Y, MAKER_POS[1] - 0.05)
            _wait(page, "window.__state.stage >= 2")
            page.screenshot(path=str(shots / "browser-carry.png"))
            # Pour: tilt, wait for the mix to run out, tilt back.
            _tilt(page, 110.0, tol=6.0)
            t0 = page.evaluate("window.__state.simTime")
            _wait(page, f"window.__state.counts.in_container <= 3 || "
                        f"window.__state.simTime > {t0 + 6}", polling=50)
            page.screenshot(path=str(shots / "browser-pour.png"))
            _tilt(page, 0.0)
            _wait(page, "window.__state.stage >= 3")
            # Put it back where it was and let go.
            _move(page, X, CONTAINER_POS[0])
            _move(page, Y, CONTAINER_POS[1])
            _move(page, Z, GRASP_Z)
            # The table (or a spilled particle) stops the mug before a low target: wait for it
            # to rest there.
            _wait(page, f"window.__state.container[2] < {CONTAINER_POS[2] + 0.015}")
            page.keyboard.press("Space")
            _wait(page, "!window.__state.holding && window.__state.stage >= 4")
            _move(page, Y, CONTAINER_POS[1] - 0.12, tol=0.02)
            page.keyboard.press("Enter")
            _wait(page, "window.__state.phase === 'scored'")
            score = page.evaluate("window.__state.lastScore")
            assert page.is_visible("#score") and "points" in page.inner_text("#score-body")
            page.screenshot(path=str(shots / "browser-score.png"))
            assert errors == []
        finally:
            browser.close()

    assert score["status"] == "complete"
    store = EpisodeStore.open(srv.store)
    (meta,) = store.list()
    assert meta["status"] == "complete" and meta["player"].startswith("web:")
    assert meta["episode_id"] == score["episode_id"]
    tl = Timeline.from_episode(store.get(meta["episode_id"]))
    assert len(tl.holds_tt("grasp", "hand", "mug")) >= 1
    assert any(k[0] == "pour" for k in tl.events)
    # Particles on the maker at the end: in its region and touching it.
    on_maker = [p for p in tl.liquids["mix"]
                if tl.holds("in", p, "pancake_maker", t=tl.t_end)
                and tl.holds("contacts", p, "pancake_maker", t=tl.t_end)]
    assert len(on_maker) >= 1 and score["score"]["on_maker"] >= 1
