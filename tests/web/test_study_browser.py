"""A whole study in a real headless Chromium: two participants from a recruitment link, consent,
practice, trials, a reload mid-trial, the completion code; then the admin page and a withdrawal.

The participants steer with absolute targets (``window.__play.target``, what any client of the
protocol may send) so that each trial takes a few seconds; tests/web/test_browser.py plays a
whole trial with real key presses.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import pytest

from taskgames.record.participants import Participants
from taskgames.record.plan import Plan
from taskgames.record.store import EpisodeStore
from taskgames.record.study import load_study
from taskgames.sim.kitchen import CONTAINER_POS
from taskgames.web.server import find_three

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
WAIT = 120_000
TOKEN = "admin-token-of-the-test-study-0123"
TASKGAMES = str(Path(sys.executable).with_name("taskgames"))
GRASP = CONTAINER_POS + np.array([0.0, 0.0, 0.045])
SHOTS = os.environ.get("TASKGAMES_SHOTS")

STUDY = """
id = "pour-test"
title = "Pouring test study"
researcher = "Dr. Tess Ter, Robot Lab, Example University"
contact = "tess.ter@example.org"
age_min = 21
retention = "3 years after the study"
[consent]
version = "2027-02"
text = "You are invited to a test study of pouring."
[[games]]
game = "pour-no-spill"
trials = 2
practice = 1
assignment = "latin-square"
conditions = { viscosity = [2, 6] }
[breaks]
every = 2
seconds = 1
[completion]
code = "DONE2027X"
redirect_url = "https://app.prolific.com/submissions/complete?cc=DONE2027X"
"""


def _wait(page, cond: str, timeout: int = WAIT) -> None:
    try:
        page.wait_for_function(cond, polling=50, timeout=timeout)
    except Exception as exc:
        state = page.evaluate("JSON.stringify(window.__admin || "
                              "{...window.__state, instructions: undefined})")
        raise AssertionError(f"timed out waiting for {cond}; page state: {state}") from exc


def _go(page, pos, grip=0.0, tol=0.008) -> None:
    """Steer the hand to ``pos`` and wait until it is there."""
    pos = [float(v) for v in pos]
    page.evaluate(f"window.__play.target({pos}, 0, {grip})")
    _wait(page, f"Math.hypot(...window.__state.hand.map((h, i) => h - {pos}[i])) < {tol}")


def _grasp(page) -> None:
    page.evaluate("window.__orbit.az = -Math.PI / 2")  # pour towards +y, as the scripts do
    _go(page, GRASP + [0.0, -0.17, 0.0])
    _go(page, GRASP)
    page.evaluate(f"window.__play.target({[float(v) for v in GRASP]}, 0, 1)")
    _wait(page, "window.__state.holding")


def _play(page, index: int, *, practice: bool, idle_s: float = 0.0) -> dict:
    """Play the trial at ``index`` (grasp, hold still for ``idle_s`` simulated seconds,
    finish) and return its score event."""
    _wait(page, f"window.__state.phase === 'playing' && window.__state.trial === {index} && "
                "window.__state.frames > 2")
    assert page.evaluate("window.__state.practice") is practice
    label = page.inner_text("#trial")
    assert ("Practice trial" in label) is practice
    _grasp(page)
    if idle_s:
        t = page.evaluate("window.__state.simTime")
        _wait(page, f"window.__state.simTime > {t + idle_s}")
    page.keyboard.press("Enter")  # not all steps done: the first press asks again
    page.keyboard.press("Enter")
    _wait(page, f"window.__state.phase === 'scored' && window.__state.lastScore.trial === {index}")
    score = page.evaluate("window.__state.lastScore")
    assert score["status"] == "complete" and score["stored"] and score["counted"]
    card = page.inner_text("#score-body")
    assert "points" in card and "spilled" in card and "100 × (on the maker" in card
    return score


def _shot(page, name: str) -> None:
    """Keep a screenshot when TASKGAMES_SHOTS names a folder."""
    if SHOTS:
        page.screenshot(path=str(Path(SHOTS) / f"study-{name}.png"))


def _next(page) -> None:
    _wait(page, "window.__state.breakLeft <= 0")
    page.keyboard.press("Enter")


def _participant(browser, url: str, pid: str, *, reload_in: int | None) -> dict:
    page = browser.new_page(viewport={"width": 640, "height": 420})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{url}/?low&PROLIFIC_PID={pid}")
    _wait(page, "window.__state && window.__state.phase === 'consent' && "
                "!document.getElementById('accept').disabled")
    consent = page.inner_text("#consent")
    _shot(page, f"consent-{pid}")
    for needed in ("Dr. Tess Ter", "tess.ter@example.org", "3 years after the study", "21",
                   "2027-02", pid):
        assert needed in consent, needed
    page.click("#accept")
    if reload_in is None:
        # T/G tilt towards the view's forward direction: looking along -x turns the hand to
        # pour along -x (yaw 90), looking along +y back to yaw 0.
        _wait(page, "window.__state.phase === 'playing' && window.__state.frames > 2")
        page.evaluate("window.__orbit.az = 0")
        _wait(page, "Math.abs(window.__state.yaw - 90) < 1")
        page.evaluate("window.__orbit.az = -Math.PI / 2")
        _wait(page, "Math.abs(window.__state.yaw) < 1")
    # The second participant holds still for longer than the idle flag's 8 s in the practice
    # trial: flagged, however long the trials take on a loaded machine (the short flag's
    # 2 s need not hold then).
    scores = [_play(page, 0, practice=True, idle_s=0.0 if reload_in is not None else 8.5)]
    _next(page)
    scores.append(_play(page, 1, practice=False))
    assert scores[-1]["break_s"] == 1.0  # the study's break before the third trial
    assert page.is_visible("#break")
    _shot(page, f"score-{pid}")
    _next(page)
    if reload_in == 2:
        _wait(page, "window.__state.phase === 'playing' && window.__state.trial === 2")
        _grasp(page)  # the trial holds a demonstration now: it is stored abandoned
        page.reload()
        _wait(page, "window.__state && window.__state.phase === 'consent' && "
                    "!document.getElementById('accept').disabled")
        _shot(page, "resume")
        assert "trial 3 of 3" in page.inner_text("#accept")
        page.click("#accept")
    scores.append(_play(page, 2, practice=False))
    assert scores[-1]["last"]
    assert scores[-1]["total"] == sum(s["score"]["points"] for s in scores[1:])
    _next(page)
    _wait(page, "window.__state.phase === 'done' && window.__state.completion !== null")
    assert page.is_visible("#end") and page.inner_text("#end-code") == "DONE2027X"
    _shot(page, f"end-{pid}")
    assert page.get_attribute("#end-link", "href").endswith("cc=DONE2027X")
    assert errors == []
    page.close()
    return {"scores": scores}


def _cli(*args: str) -> str:
    r = subprocess.run([TASKGAMES, *args], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def _ids_stored(store: Path) -> dict[str, set[str]]:
    """The episode ids the store and its SQL catalog hold (every status)."""
    eps = {m["episode_id"] for m in EpisodeStore.open(store).list()}
    out = _cli("sql", "SELECT episode_id FROM all_episodes", "--store", str(store), "--json")
    sql = {json.loads(line)["episode_id"] for line in out.splitlines() if line.strip()}
    return {"store": eps, "sql": sql}


def _ids_everywhere(store: Path, tmp: Path) -> dict[str, set[str]]:
    """The episode ids each way of reading the store sees (flagged and practice ones too)."""
    ids = _ids_stored(store)
    inc = ("--include-flagged", "--include-practice")
    answers = json.loads(_cli("query", "timeline(TL)", "--store", str(store), "--json", *inc))
    query = {a["TL"] for a in answers["answers"]}
    stats = {r["episode_id"] for r in
             json.loads(_cli("stats", "--store", str(store), "--json", *inc))}
    return {**ids, "query": query, "stats": stats}


def _start_report(store: Path, tmp: Path):
    """Start ``taskgames report`` (the slowest reader); :func:`_report` collects it."""
    out = tmp / "report.html"
    proc = subprocess.Popen([TASKGAMES, "report", "--store", str(store), "--out", str(out),
                             "--include-flagged", "--include-practice"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc, out


def _report(started) -> tuple[int, str]:
    """The number of episodes the report says it read, and its text."""
    proc, out = started
    text, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, text
    html = out.read_text()
    return int(re.search(r"(\d+) episodes \(", html).group(1)), html


def test_a_whole_study_in_the_browser(start_server, tmp_path):
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing; `make browser-deps` installs Debian's chromium")
    assert find_three() is not None, "three.js is missing: run `npm ci` in the repository root"
    from playwright.sync_api import sync_playwright

    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    study = load_study(path)
    srv = start_server(study=study, admin_token=TOKEN, seed=5)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            _participant(browser, srv.url, "PA5f1a2b3c", reload_in=2)
            _participant(browser, srv.url, "PB60c0ffee", reload_in=None)
            admin = _admin(browser, srv.url, srv.store)
        finally:
            browser.close()

    # What the store holds: every episode names its participant, study, consent and practice.
    store = EpisodeStore.open(srv.store)
    metas = store.list()
    by = {p: [m for m in metas if m.get("participant") == p] for p in ("PA5f1a2b3c", "PB60c0ffee")}
    with Participants(srv.store) as people:
        recs = {r.pid: r for r in people.list("pour-test")}
    assert set(recs) == {"PB60c0ffee"}  # PA was withdrawn from the admin page
    rec = recs["PB60c0ffee"]
    assert rec.consent_version == "2027-02" and rec.consent_hash == study.consent_hash()
    assert rec.trials_done == 3 and rec.completion_shown is not None
    assert by["PA5f1a2b3c"] == []  # every episode of the withdrawn participant is gone
    b = sorted(by["PB60c0ffee"], key=lambda m: m["trial"])
    assert [m["trial"] for m in b] == [0, 1, 2] and [m["practice"] for m in b] == [True, False,
                                                                                  False]
    for m in b:
        assert m["study"] == "pour-test" and m["consent_version"] == "2027-02"
        assert m["consent_time"] == rec.consent_time and m["consent_hash"] == rec.consent_hash
        assert m["status"] == "complete" and m["player"] == "web:PB60c0ffee"
    # Withdrawal removed exactly PA's episodes from every way of reading the store (query,
    # stats and report read complete episodes; the store and all_episodes every status).
    mine_b = {m["episode_id"] for m in b}
    before, after = admin["ids_before"], admin["ids_after"]
    assert before["store"] == before["sql"] and len(before["store"]) == 7
    assert mine_b < before["store"]
    for way in after:
        assert after[way] == mine_b, way
    n, html = admin["report"]
    assert n == 3 and "web:PB60c0ffee" in html and "PA5f1a2b3c" not in html
    # The plan: the Latin square gave each participant both viscosities once.
    with Plan(srv.store) as plan:
        counts = {c["condition"]["viscosity"]: c for c in plan.counts("pour-test")}
    assert {v: (c["planned"], c["done"]) for v, c in counts.items()} == {2: (1, 1), 6: (1, 1)}
    # The export held both participants' episodes and the participants table.
    assert admin["export"]["participants"] == {"PA5f1a2b3c", "PB60c0ffee"}
    assert len(admin["export"]["episodes"]) == len(admin["ids_before"]["store"])


def _admin(browser, url: str, store: Path) -> dict:
    """Refused without and with a wrong token; with the token: both participants, balanced
    counts, the export; then withdraw the first participant from the page."""
    # The page's Content-Security-Policy forbids eval, which Playwright's waits use.
    page = browser.new_context(viewport={"width": 1100, "height": 800}, bypass_csp=True,
                               accept_downloads=True).new_page()
    page.goto(f"{url}/admin")
    _wait(page, "window.__admin && !window.__admin.ok")
    assert page.is_visible("#login") and not page.is_visible("#main")
    r = page.request.get(f"{url}/admin/api/overview")
    assert r.status == 401 and "admin token required" in r.json()["error"]
    page.fill("#token", "wrong-token-wrong-token")
    page.click("#login button")
    _wait(page, "window.__admin.error !== null && window.__admin.error.includes('wrong')")
    assert not page.is_visible("#main")
    page.fill("#token", TOKEN)
    page.click("#login button")
    _wait(page, "window.__admin.ok && window.__admin.data.participants.length === 2")
    d = page.evaluate("window.__admin.data")
    text = page.inner_text("#main")
    assert "PA5f1a2b3c" in text and "PB60c0ffee" in text and "3 of 3" in text
    assert "balanced" in page.inner_text("#balance")
    assert all(c["planned"] == 2 and c["done"] == 2 for c in d["plan"]), d["plan"]
    _shot(page, "admin")
    before = {p["participant"]: p["episodes"] for p in d["participants"]}
    assert before["PA5f1a2b3c"] == 4 and before["PB60c0ffee"] == 3  # PA: one abandoned too
    flagged = {e["episode_id"]: [f["code"] if isinstance(f, dict) else f for f in e["flags"]]
               for e in d["flagged"]}
    assert any("idle" in codes for codes in flagged.values()), flagged

    with page.expect_download() as dl:
        page.click("#export")
    tar_path = dl.value.path()
    with tarfile.open(tar_path) as tar:
        names = tar.getnames()
        people = json.load(tar.extractfile("pour-test/participants.json"))
    export = {"participants": {p["participant"] for p in people},
              "episodes": {n.split("/")[2] for n in names if n.count("/") >= 3}}

    ids_before = _ids_stored(store)
    page.on("dialog", lambda dlg: dlg.accept())
    page.click("button[data-participant='PA5f1a2b3c']")
    _wait(page, "window.__admin.withdrawn.length === 1")
    assert page.evaluate("window.__admin.withdrawn[0].episodes_removed") == 4
    _wait(page, "window.__admin.data.participants.length === 1")
    report = _start_report(store, Path(tar_path).parent)
    ids_after = _ids_everywhere(store, Path(tar_path).parent)
    report = _report(report)
    page.close()
    return {"before": before, "export": export, "ids_before": ids_before,
            "ids_after": ids_after, "report": report}
