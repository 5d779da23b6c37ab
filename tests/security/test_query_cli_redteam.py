"""Red team: `taskgames query` as a whole process (issue 12): hostile goals, rule files and
parameters end in one line on stderr and exit status 2, never a traceback."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from taskgames.record.episode import write_episode
from taskgames.timeline.synthetic import scripted_pour

EXE = shutil.which("taskgames", path=str(Path(sys.executable).parent)) or "taskgames"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    for i in range(2):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i)
        write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)
    return root


def run(store, *args, cwd=None, timeout=60):
    t0 = time.monotonic()
    r = subprocess.run([EXE, "query", *args, "--store", str(store)], capture_output=True,
                       text=True, cwd=cwd, timeout=timeout)
    return r, time.monotonic() - t0


def refused(store, *args, needle="", cwd=None):
    r, took = run(store, *args, cwd=cwd)
    assert r.returncode == 2, (r.stdout, r.stderr)
    # The error is the last line (an "indexing N episodes" note may come before it).
    assert "Traceback" not in r.stderr, r.stderr
    err = r.stderr.strip().splitlines()[-1]
    assert err.startswith("error ("), r.stderr
    assert needle in err, err
    return err, took


def test_shell_escape(store, tmp_path):
    goal = "print_message(error, format(\"~@\", [shell('id > pwned.txt')]))"
    refused(store, goal, needle="print_message/2", cwd=tmp_path)
    assert not (tmp_path / "pwned.txt").exists()


def test_shell_escape_from_rule_file(store, tmp_path):
    rules = tmp_path / "r.pl"
    rules.write_text("go :- print_message(warning, format(\"~@\", [shell('id > pwned.txt')])).\n")
    refused(store, "go", "--rules", str(rules), needle="r.pl:1", cwd=tmp_path)
    assert not (tmp_path / "pwned.txt").exists()


def test_uncatchable_time_limit(store):
    err, took = refused(store, "repeat, fail", "--timeout", "2", needle="time limit")
    assert took < 2 + 1 + 3  # the limit + 1 s + starting the process and reading the store
    refused(store, "catch((repeat,fail),_,true), repeat, fail", "--timeout", "2",
            needle="catch/3")
    refused(store, "sleep(30)", "--timeout", "2", needle="sleep/1")


@pytest.mark.parametrize("args, needle", [
    (["--timeout", "0"], "timeout must be"), (["--timeout", "-1"], "timeout must be"),
    (["--timeout", "nan"], "timeout must be"), (["--limit", "0"], "limit must be"),
    (["--limit", "-1"], "limit must be"),
])
def test_bad_parameters(store, args, needle):
    refused(store, "timeline(TL)", *args, needle=needle)


def test_trailing_text(store, tmp_path):
    refused(store, "true. shell('touch pwned')", needle="one goal per query", cwd=tmp_path)
    assert not (tmp_path / "pwned").exists()


def test_normal_query_still_works(store):
    r, _ = run(store, "timeline(TL)", "--json")
    assert r.returncode == 0 and '"ep-0"' in r.stdout and '"ep-1"' in r.stdout
