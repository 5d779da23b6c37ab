"""A damaged episode, a copied folder or a garbage store.json: every command says the same.

Stores are built here from scripted pours (``timeline.synthetic``: schema tables, no physics),
so ``stats``, ``report`` and ``query`` have real timelines to work on.
"""

import json
import re
import shutil

import pytest
from typer.testing import CliRunner

from taskgames.cli import app
from taskgames.record.store import EpisodeStore
from taskgames.timeline.synthetic import scripted_pour

runner = CliRunner()
GOOD, BAD = "ep-0", "ep-1"


def _truncate(path):
    path.write_bytes(path.read_bytes()[:100])


def _dir_instead(path):
    path.unlink()
    path.mkdir()
    (path / "x").write_text("x")


DAMAGE = {
    "truncated world.parquet": ("world.parquet", _truncate, "world.parquet: cannot be read"),
    "empty world.parquet": ("world.parquet", lambda p: p.write_bytes(b""),
                            "world.parquet: cannot be read"),
    "garbage contacts.parquet": ("contacts.parquet", lambda p: p.write_bytes(b"PAR1 oops" * 50),
                                 "contacts.parquet: cannot be read"),
    "invalid meta.json": ("meta.json", lambda p: p.write_text('{"schema_version": 1,'),
                          "meta.json: is not valid JSON"),
    "meta.json is a directory": ("meta.json", _dir_instead, "meta.json: is not a file"),
    "world.parquet is a directory": ("world.parquet", _dir_instead,
                                     "world.parquet: is not a file"),
}


def _pours(root, n=2, statuses=("complete",) * 2):
    store = EpisodeStore.create(root)
    for i in range(n):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i, seed=i, rate=50.0, n_spill=i,
                           condition={"viscosity": 2 + i, "container": "mug", "fill_level": None})
        store.add({**ep.meta, "status": statuses[i]}, ep.world, ep.contacts, ep.inputs)
    return store


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    return _pours(tmp_path_factory.mktemp("pours") / "store").path


@pytest.fixture
def store(pristine, tmp_path):
    return shutil.copytree(pristine, tmp_path / "store")


def _damage(store, kind, eid=BAD):
    fname, how, _ = DAMAGE[kind]
    how(store / eid / fname)


def _one_line(r, text):
    """``text`` is said on one line of stderr, and no traceback."""
    assert "Traceback" not in r.output and r.exception is None or isinstance(
        r.exception, SystemExit), r.output
    lines = [x for x in r.stderr.splitlines() if text in x]
    assert len(lines) == 1, r.stderr


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_one_damaged_episode_is_skipped_named_and_counted(store, kind):
    _damage(store, kind)
    want = f"skipped 1 damaged episode: {BAD}: {DAMAGE[kind][2]}"
    r = runner.invoke(app, ["stats", "--store", str(store), "--json"])
    assert r.exit_code == 0, r.output
    assert [row["episode_id"] for row in json.loads(r.stdout)] == [GOOD]
    _one_line(r, want)
    r = runner.invoke(app, ["stats", "--store", str(store), "--strict"])
    assert r.exit_code == 1 and ": 1 episode in" in r.stdout and "(1 damaged skipped)" in r.stdout
    _one_line(r, want)
    r = runner.invoke(app, ["sql", "SELECT episode_id, count(*) AS n FROM world GROUP BY "
                                   "episode_id", "--store", str(store), "--json"])
    assert r.exit_code == 0, r.output
    assert [json.loads(x)["episode_id"] for x in r.stdout.splitlines()] == [GOOD]
    _one_line(r, want.split(": ")[0])
    r = runner.invoke(app, ["episodes", "list", "--store", str(store), "--json"])
    assert r.exit_code == 0, r.output
    meta_damaged = DAMAGE[kind][0] == "meta.json"
    listed = [json.loads(x)["episode_id"] for x in r.stdout.splitlines()]
    assert listed == ([GOOD] if meta_damaged else [GOOD, BAD])  # list reads meta.json only
    # the damaged episode can be deleted, whatever is broken
    r = runner.invoke(app, ["episodes", "delete", BAD, "--store", str(store), "--yes"])
    assert r.exit_code == 0 and f"deleted {BAD}" in r.output, r.output
    assert not (store / BAD).exists() and EpisodeStore.open(store).ids() == [GOOD]
    r = runner.invoke(app, ["stats", "--store", str(store), "--strict", "--json"])
    assert r.exit_code == 0 and "skipped" not in r.output


def test_report_and_query_skip_damaged_episodes(tmp_path):
    store = _pours(tmp_path / "store", n=4, statuses=("complete",) * 4).path
    _damage(store, "invalid meta.json", "ep-1")
    _damage(store, "truncated world.parquet", "ep-2")
    out = tmp_path / "r.html"
    r = runner.invoke(app, ["report", "--store", str(store), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "skipped 2 damaged episodes:" in r.stderr
    assert "  ep-1: meta.json: is not valid JSON" in r.stderr
    assert "  ep-2: world.parquet: cannot be read as Parquet" in r.stderr
    text = out.read_text()
    assert "episodes: 2 complete" in text and "left out (damaged): 2: ep-1 (" in text
    r = runner.invoke(app, ["report", "--store", str(store), "--out", str(out), "--strict"])
    assert r.exit_code == 1 and str(out.resolve()) in r.stdout
    r = runner.invoke(app, ["query", "holds_tt(held(hand, mug), I, TL)", "--store", str(store),
                            "--json"])
    assert r.exit_code == 0, r.output
    answers = json.loads(r.stdout)["answers"]
    assert sorted({a["TL"] for a in answers}) == ["ep-0", "ep-3"]


def test_garbage_store_json_is_refused_alike_by_every_command(store, tmp_path):
    (store / "store.json").write_text("{garbage")
    commands = [["stats"], ["report", "--out", str(tmp_path / "r.html")], ["episodes", "list"],
                ["sql", "SELECT 1"], ["query", "true"], ["index"],
                ["collect", "--game", "pour-amount", "--trials", "1"],
                ["episodes", "delete", GOOD, "--yes"]]
    for cmd in commands:
        r = runner.invoke(app, [*cmd, "--store", str(store)])
        assert r.exit_code == 2, (cmd, r.output)
        said = " ".join(re.sub(r"[│╭╮╰╯─]", " ", r.output).split())  # query's box, if any
        assert "is not valid JSON" in said and '"version": 1}' in said, (cmd, said)
        assert "Traceback" not in r.output
    assert (store / GOOD).is_dir()


def test_copied_episode_folder_is_skipped_not_read_twice(store, caplog):
    shutil.copytree(store / GOOD, store / "ep-0-copy")
    st = EpisodeStore.open(store)
    skipped = []
    assert [m["episode_id"] for m in st.list(skipped=skipped)] == [GOOD, BAD]
    assert skipped[0][0] == "ep-0-copy" and "its meta.json is episode 'ep-0'" in skipped[0][1]
    assert "ep-0-copy" in caplog.text and "'ep-0'" in caplog.text
    n = st.sql("SELECT episode_id, count(*) AS n FROM world GROUP BY episode_id ORDER BY 1")
    single = st.sql(f"SELECT count(*) AS n FROM read_parquet('{store / GOOD}/world.parquet')")
    assert n.column("episode_id").to_pylist() == [GOOD, BAD]
    assert n.column("n")[0].as_py() == single.column("n")[0].as_py()
    assert [e.episode_id for e in st] == [GOOD, BAD]
    r = runner.invoke(app, ["stats", "--store", str(store), "--json"])
    assert [row["episode_id"] for row in json.loads(r.stdout)] == [GOOD, BAD]
    assert "skipped 1 damaged episode: ep-0-copy: its meta.json is episode 'ep-0'" in r.stderr
    r = runner.invoke(app, ["query", "holds_tt(held(hand, mug), I, TL)", "--store", str(store),
                            "--json"])
    assert r.exit_code == 0, r.output
    assert sorted({a["TL"] for a in json.loads(r.stdout)["answers"]}) == [GOOD, BAD]


def test_complete_is_the_default_and_the_others_are_reachable_by_name(tmp_path):
    store = _pours(tmp_path / "store", statuses=("complete", "abandoned"))
    assert store.sql("SELECT episode_id FROM episodes").to_pylist() == [{"episode_id": GOOD}]
    assert store.sql("SELECT DISTINCT episode_id FROM world").to_pylist() == [
        {"episode_id": GOOD}]
    assert store.sql("SELECT episode_id, status FROM all_episodes ORDER BY 1").to_pylist() == [
        {"episode_id": GOOD, "status": "complete"}, {"episode_id": BAD, "status": "abandoned"}]
    for view in ("world", "contacts", "inputs"):
        ids = store.sql(f"SELECT DISTINCT episode_id FROM all_{view} ORDER BY 1")
        assert ids.column("episode_id").to_pylist() == [GOOD, BAD], view
    lines = runner.invoke(app, ["episodes", "list", "--store", str(store.path), "--json"]).stdout
    assert [json.loads(x)["episode_id"] for x in lines.splitlines()] == [GOOD]
    r = runner.invoke(app, ["episodes", "list", "--store", str(store.path), "--status", "all"])
    assert r.exit_code == 0 and "2 episodes in" in r.stdout and BAD in r.stdout
    r = runner.invoke(app, ["episodes", "list", "--store", str(store.path), "--status",
                            "abandoned", "--json"])
    assert [json.loads(x)["episode_id"] for x in r.stdout.splitlines()] == [BAD]
    r = runner.invoke(app, ["episodes", "list", "--store", str(store.path), "--status", "done"])
    assert r.exit_code == 2 and "status 'done' is not one of complete, abandoned" in r.output
    r = runner.invoke(app, ["stats", "--store", str(store.path), "--json"])
    assert [row["episode_id"] for row in json.loads(r.stdout)] == [GOOD]
    r = runner.invoke(app, ["sql", "SELECT * FROM nope", "--store", str(store.path)])
    assert r.exit_code == 2 and "all_episodes" in r.output


def test_episode_repr_is_short_and_iteration_lazy(store):
    st = EpisodeStore.open(store)
    ep = st.get(GOOD)
    text = repr(ep)
    assert len(text) < 200 and "'ep-0'" in text and "pour-no-spill" in text
    assert f"world {ep.world.num_rows}" in text and "<mujoco" not in text
    _damage(store, "truncated world.parquet")
    lazy = list(st)  # reads meta.json only: the damaged table is not touched
    assert [e.episode_id for e in lazy] == [GOOD, BAD]
    assert all("world not read" in repr(e) for e in lazy)
    assert lazy[0].world.num_rows == ep.world.num_rows and "world not read" not in repr(lazy[0])
    with pytest.raises(Exception, match="world.parquet: cannot be read as Parquet"):
        lazy[1].world  # noqa: B018 - the read is the point
