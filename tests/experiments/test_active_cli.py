"""``taskgames active-learn`` refuses bad settings before any work: one line, exit 2."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from taskgames.cli import app

runner = CliRunner()


@pytest.mark.parametrize(("args", "words"), [
    (["--rounds", "3", "--budget", "2"], "--budget 2 is less than one episode a round"),
    (["--rounds", "0"], "--rounds must be from 1 to 50"),
    (["--seeds", "0,x"], "--seeds takes whole numbers separated by commas"),
    (["--targets", "ten"], "--targets takes whole numbers"),
    (["--per-situation", "0"], "--per-situation must be from 1 to 100"),
    (["--new-weight", "101"], "--new-weight must be from 1 to 100"),
    (["--n-average", "0"], "--n-average must be from 1 to 20"),
    (["--store", "/nonexistent/store"], "no episode store at '/nonexistent/store'"),
    (["--features", "rate,poured"], "--features 'rate,poured': features must start with"),
    (["--features", "togo,weight"], "--features 'togo,weight': features must start with"),
])
def test_bad_settings_one_line_exit_2(args, words, tmp_path):
    store = tmp_path / "episodes"
    store.mkdir()
    full = ["active-learn", "--store", str(store), "--out", str(tmp_path / "o"), *args]
    r = runner.invoke(app, full)
    assert r.exit_code == 2, (r.output, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], r.stderr


def test_refusals_from_the_experiment_are_one_line(tmp_path):
    """Settings the loop refuses (unknown strategy) come out through the same one line."""
    from taskgames.record.store import EpisodeStore

    store = tmp_path / "episodes"
    EpisodeStore.create(store)
    r = runner.invoke(app, ["active-learn", "--store", str(store), "--out", str(tmp_path / "o"),
                            "--strategies", "greedy"])
    assert r.exit_code == 2
    assert r.stderr.strip() == ("error: unknown strategies ['greedy']; choose from "
                                "['active', 'uniform']")
