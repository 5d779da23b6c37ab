"""`taskgames query` and `taskgames stats` on a store of scripted pours."""

import json

import pytest
from typer.testing import CliRunner

from taskgames.cli import app
from taskgames.kb import POUR_RULE
from taskgames.record.episode import write_episode
from taskgames.timeline.synthetic import scripted_pour

runner = CliRunner()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    for i, visc in enumerate((2, 5)):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i, n_spill=i * 3,
                           condition={"viscosity": visc, "container": "mug", "fill_level": None})
        write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)
    return root


def test_query_json_and_where(store):
    r = runner.invoke(app, ["query", "holds_tt(held(hand, mug), I, TL)", "--store", str(store),
                            "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert sorted(a["TL"] for a in out["answers"]) == ["ep-0", "ep-1"]
    r = runner.invoke(app, ["query", "timeline(TL)", "--store", str(store), "--where",
                            "viscosity=5", "--json"])
    assert json.loads(r.output)["answers"] == [{"TL": "ep-1"}]


def test_query_with_rules_prints_a_table(store):
    r = runner.invoke(app, ["query", "occurs(pour(Mug, Pan))", "--store", str(store),
                            "--rules", str(POUR_RULE)])
    assert r.exit_code == 0, r.output
    assert "pancake_maker" in r.output and "Mug" in r.output


def test_query_refused_and_syntax_errors_exit_2(store):
    r = runner.invoke(app, ["query", "shell('ls')", "--store", str(store)])
    assert r.exit_code == 2 and "refused by the sandbox" in r.output
    r = runner.invoke(app, ["query", "holds_tt(foo(", "--store", str(store)])
    assert r.exit_code == 2 and "syntax error" in r.output


def test_query_bad_where_and_missing_store(store, tmp_path):
    r = runner.invoke(app, ["query", "timeline(T)", "--store", str(store), "--where", "game"])
    assert r.exit_code != 0 and "key=value" in r.output
    r = runner.invoke(app, ["query", "timeline(T)", "--store", str(tmp_path / "none")])
    assert r.exit_code != 0 and "no episode store" in r.output


def test_stats_json(store):
    r = runner.invoke(app, ["stats", "--store", str(store), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert [(x["episode_id"], x["spilled"], x["on_maker"]) for x in rows] == [
        ("ep-0", 0, 16), ("ep-1", 3, 16)]
    r = runner.invoke(app, ["stats", "--store", str(store), "--where", "viscosity=2"])
    assert r.exit_code == 0 and "ep-0" in r.output and "ep-1" not in r.output


def test_query_skips_a_damaged_episode_and_says_so(tmp_path):
    root = tmp_path / "store"
    for i in range(2):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i)
        write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)
    (root / "ep-1" / "meta.json").write_text("{ not json")
    for args, code in (([], 0), (["--strict"], 1)):
        r = runner.invoke(app, ["query", "timeline(TL)", "--store", str(root), "--json", *args])
        assert r.exit_code == code, r.output
        assert "skipped 1 damaged episode: ep-1" in r.output
        assert '{"TL": "ep-0"}' in r.output and '"ep-1"' not in r.output.split("skipped")[-1]
