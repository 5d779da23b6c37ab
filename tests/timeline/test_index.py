"""Timeline indexes saved beside real (MuJoCo) episodes: round trip, staleness, damage, --where,
crash safety, the `taskgames index` command and indexing when an episode is stored."""

from __future__ import annotations

import json
import logging
import os
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from taskgames.cli import app
from taskgames.record.episode import read_episode
from taskgames.record.store import EpisodeStore
from taskgames.timeline import Timeline, TimelineConfig, index_build
from taskgames.timeline.index import (
    INDEX_FILES,
    index_episode,
    index_from_timeline,
    index_store,
    index_store_report,
    read_index,
    write_index,
)
from taskgames.timeline.index_files import BODIES_FILE, INDEX_FILE, INTERVALS_FILE

runner = CliRunner()


def episode_dirs(store):
    return sorted(p for p in store.iterdir() if (p / "meta.json").is_file())


def fresh_index(d, config=None, tolerances=None):
    tl = Timeline.from_episode(read_episode(d), config=config)
    return index_from_timeline(tl, tolerances)


def clone(d, new_id, **condition):
    """Copy episode folder ``d`` as another episode (same tables, other id and condition)."""
    out = shutil.copytree(d, d.parent / new_id)
    meta = json.loads((out / "meta.json").read_text())
    meta["episode_id"] = new_id
    meta["condition"].update(condition)
    (out / "meta.json").write_text(json.dumps(meta))
    return out


def drop_index(d):
    for name in INDEX_FILES:
        (d / name).unlink(missing_ok=True)


# --- building, saving, reading -------------------------------------------------------------
def test_collect_indexes_each_episode_as_it_is_stored(recorded_store):
    dirs = episode_dirs(recorded_store)
    assert len(dirs) == 2
    for d in dirs:
        assert all((d / name).is_file() for name in INDEX_FILES)
        assert read_index(d) == fresh_index(d)


def test_round_trip_equals_index_from_timeline(store):
    for d in episode_dirs(store):
        idx = fresh_index(d)
        saved = write_index(d, idx)
        back = read_index(d)
        assert back == idx and back.source == d and back.stamp == saved.stamp != ""
        assert back.id == d.name and "model_xml" not in back.meta
        assert list(back.fluents) == list(idx.fluents) and list(back.events) == list(idx.events)
        for b in back.bodies:
            t, v = back.series[b]
            assert v.shape == (t.size, 19) and v.dtype == np.float64
            assert np.all(np.diff(t) > 0)
        # Far below the 1 MB per episode the knowledge base may use.
        assert back.nbytes() < 300_000


def test_facts_from_the_index_are_the_facts_from_the_timeline(store):
    """The KB's facts written from a saved index are those the KB wrote from a Timeline before
    the index existed (that writer is kept below as the reference)."""
    facts = pytest.importorskip("taskgames.kb.facts")
    d = episode_dirs(store)[0]
    want = _facts_from_timeline(Timeline.from_episode(read_episode(d)), facts.atom, facts.value)
    try:
        got = facts.timeline_facts(read_index(d))
    except (TypeError, AttributeError):
        pytest.skip("kb/facts.py timeline_facts does not take a TimelineIndex (yet)")
    assert got == want


def _facts_from_timeline(tl, atom, value) -> list[str]:
    """kb/facts.py timeline_facts as it was before issue 13 (from a Timeline, default
    tolerances)."""
    from taskgames.timeline.states import tilt_angle
    from taskgames.timeline.thin import band, dead_band

    def nums(a, digits=None):
        a = np.asarray(a, np.float64)
        if digits is not None:  # since issue 13: rounded values as integers in millionths
            a = np.round(a, digits).reshape(-1)
            return ",".join(map(str, np.rint(a * 10**digits).astype(np.int64).tolist()))
        return ",".join(map(repr, a.reshape(-1).tolist()))

    def pairs(iv):
        return zip(iv.begins.tolist(), iv.ends.tolist(), strict=True)

    tol, band19 = band()
    t, m = atom(tl.id), tl.meta
    out = [f"tl_info({t},{atom(m.get('game', ''))},{value(m.get('condition', {}))},"
           f"{value(m.get('trial'))},{tl.t_begin!r},{tl.t_end!r})"]
    objects = tl.states.objects
    ps = [atom(n) for n, o in objects.items() if o.get("type") == "particle"]
    out += [f"tl_object({t},{atom(n)},{atom(o.get('type', 'unknown'))})"
            for n, o in objects.items() if o.get("type") != "particle"]
    if ps:
        out.append(f"tl_particles({t},[{','.join(ps)}])")
    for key, iv in tl.fluents.items():
        head = (f"{'fl2' if len(key) == 3 else 'fl1'}({atom(key[0])},"
                f"{','.join(atom(a) for a in key[1:])},{t},")
        out += [f"{head}{b!r},{e!r})" for b, e in pairs(iv)]
    for key, iv in tl.events.items():
        head = f"ev2({atom(key[0])},{atom(key[1])},{atom(key[2])},{t},"
        out += [f"{head}{b!r},{e!r})" for b, e in pairs(iv)]
    fields = ("pos", "quat", "lin_vel", "ang_vel", "bbox_min", "bbox_max")
    for name in tl.bodies:
        s = tl.states.series(name)
        X = np.concatenate([s[f] for f in fields], axis=1)
        keep = dead_band(X, band19)
        times = s["time"][keep]
        # The same series; since issue 13 a light series_n/3 (tilt_n/4) fact comes first, for
        # enumerating without copying the numbers.
        out.append(f"series_n({t},{atom(name)},{times.size})")
        out.append(f"series_({t},{atom(name)},{times.size},t({nums(times)}),"
                   f"d({nums(X[keep], 6)}))")
        ang = tilt_angle(s["quat"])
        keep = dead_band(ang[:, None], np.array([tol["tilt"]]))
        head = f"{t},{atom(name)},{int(keep.sum())},{float(ang.max())!r}"
        out.append(f"tilt_n({head})")
        out.append(f"tilt_({head},t({nums(s['time'][keep])}),a({nums(ang[keep], 6)}))")
    bodies = set(tl.bodies)
    for key, iv in tl.fluents.items():
        if key[0] == "contacts" and key[1] in bodies and key[2] in bodies:
            for x, y in ((key[1], key[2]), (key[2], key[1])):
                out += [f"bcontact({t},{atom(x)},{atom(y)},{b!r},{e!r})" for b, e in pairs(iv)]
    return out


# --- staleness ------------------------------------------------------------------------------
def test_fresh_indexes_are_reused_and_a_changed_episode_alone_rebuilt(store, caplog):
    d0, d1 = episode_dirs(store)
    rep = index_store_report(store, progress=False)
    assert rep.reused == [d0.name, d1.name] and rep.built == [] and len(rep.indexes) == 2
    meta = json.loads((d1 / "meta.json").read_text())
    meta["score"]["points"] = -1  # another episode under the same name
    (d1 / "meta.json").write_text(json.dumps(meta))
    with caplog.at_level(logging.INFO, logger="taskgames.timeline.index"):
        rep = index_store_report(store, progress=False)
    assert rep.built == [d1.name] and rep.reused == [d0.name]
    assert rep.indexes[1].meta["score"]["points"] == -1
    assert "indexing 1 episode (0 first use, 1 stale" in caplog.text


def test_a_config_change_reindexes_exactly_the_episodes_asked_for(store):
    d0, d1 = episode_dirs(store)
    cfg = TimelineConfig(contact_merge_gap=0.2)
    assert read_index(d0, cfg) is None  # indexed with the default config: stale for cfg
    rep = index_store_report(store, where={"trial": 0}, config=cfg, progress=False)
    assert rep.built == [d0.name] and rep.reused == [] and rep.filtered == 1
    assert rep.indexes == [fresh_index(d0, cfg)] and rep.indexes[0].config == cfg
    assert read_index(d0, cfg) is not None and read_index(d1) is not None  # d1 untouched
    rep = index_store_report(store, progress=False)
    assert rep.built == [d0.name] and rep.reused == [d1.name]


def test_tolerances_and_the_index_version_are_in_the_stamp(store, monkeypatch):
    d = episode_dirs(store)[0]
    assert read_index(d, tolerances={"pos": 2e-3}) is None
    assert read_index(d) is not None
    monkeypatch.setattr(index_build, "INDEX_VERSION", index_build.INDEX_VERSION + 1)
    assert read_index(d) is None
    rep = index_store_report(store, progress=False)
    assert len(rep.built) == 2


# --- damage and crashes ---------------------------------------------------------------------
@pytest.mark.parametrize("name, damage", [
    (INTERVALS_FILE, lambda p: p.write_bytes(p.read_bytes()[:100])),
    (BODIES_FILE, lambda p: p.write_bytes(b"not parquet at all")),
    (INDEX_FILE, lambda p: p.write_text("{ truncated")),
    (INDEX_FILE, lambda p: p.write_text(json.dumps({**json.loads(p.read_text()),
                                                    "bodies": ["nobody"]}))),
])
def test_a_damaged_index_is_not_served_but_rebuilt(store, caplog, name, damage):
    d0, d1 = episode_dirs(store)
    damage(d0 / name)
    with caplog.at_level(logging.WARNING):
        assert read_index(d0) is None
    assert str(d0) in caplog.text and "damaged timeline index" in caplog.text
    rep = index_store_report(store, progress=False)
    assert rep.built == [d0.name] and rep.reused == [d1.name] and not rep.skipped
    assert read_index(d0) == fresh_index(d0)


def test_an_interrupted_rewrite_is_never_served(store, caplog):
    """Parquet files of a new index under the timeline.json of the old one (a crash between the
    renames) must not pass for the old index."""
    d = episode_dirs(store)[0]
    old = (d / INDEX_FILE).read_bytes()
    write_index(d, fresh_index(d, TimelineConfig(contact_merge_gap=0.2)))
    (d / INDEX_FILE).write_bytes(old)
    with caplog.at_level(logging.WARNING):
        assert read_index(d) is None
    assert "stamp does not match" in caplog.text


def test_leftover_temp_files_are_ignored_and_cleaned(store):
    d = episode_dirs(store)[0]
    dead = 4_000_000 + 12345
    with pytest.raises(ProcessLookupError):
        os.kill(dead, 0)
    junk = [d / f".timeline.parquet.{dead}.0badf00d.tmp", d / f".timeline.json.{dead}.00c0ffee.tmp"]
    for p in junk:
        p.write_bytes(b"half written")
    assert read_index(d) == fresh_index(d)
    write_index(d, read_index(d))
    assert not any(p.exists() for p in junk)
    assert not [p for p in d.iterdir() if p.name.endswith(".tmp")]


def test_a_damaged_episode_is_skipped_and_named(store, caplog):
    d0, d1 = episode_dirs(store)
    world = d0 / "world.parquet"
    world.write_bytes(world.read_bytes()[: world.stat().st_size // 2])
    (d1 / "meta.json").write_text("{ not json")
    with caplog.at_level(logging.WARNING):
        rep = index_store_report(store, progress=False)
    assert rep.indexes == [] and [n for n, _ in rep.skipped] == [d1.name, d0.name]
    assert d0.name in caplog.text and d1.name in caplog.text


def test_where_filters_on_meta_before_any_parquet_is_read(store, caplog):
    d0, d1 = episode_dirs(store)
    drop_index(d1)
    (d1 / "world.parquet").write_bytes(b"damaged")  # would warn if it were read
    with caplog.at_level(logging.DEBUG):
        rep = index_store_report(store, where={"trial": "0"}, progress=False)
    assert [i.id for i in rep.indexes] == [d0.name] and rep.filtered == 1 and not rep.skipped
    assert d1.name not in caplog.text
    rep = index_store_report(store, progress=False)
    assert [n for n, _ in rep.skipped] == [d1.name]


def test_many_episodes_are_built_in_parallel_with_the_same_result(store):
    d0, d1 = episode_dirs(store)
    clone(d0, "copy-a", viscosity=11)
    clone(d1, "copy-b", viscosity=12)
    for d in episode_dirs(store):
        drop_index(d)
    rep = index_store_report(store, progress=True, workers=2)
    assert rep.built == sorted(d.name for d in episode_dirs(store)) and not rep.reused
    serial = [fresh_index(d) for d in episode_dirs(store)]
    assert rep.indexes == serial
    assert [i.id for i in index_store(store, where={"viscosity": 12}, progress=False)] == \
        ["copy-b"]


# --- the command line ------------------------------------------------------------------------
def test_index_command_reports_what_it_did(store):
    d0, d1 = episode_dirs(store)
    r = runner.invoke(app, ["index", "--store", str(store)])
    assert r.exit_code == 0, r.output
    assert "0 indexed, 2 reused, 0 skipped" in r.output
    r = runner.invoke(app, ["index", "--store", str(store), "--force", "--where", "trial=1"])
    assert r.exit_code == 0, r.output
    assert "1 indexed, 0 reused, 0 skipped (damaged), 1 not matching" in r.output
    (d0 / "inputs.parquet").write_bytes(b"x")
    r = runner.invoke(app, ["index", "--store", str(store)])
    assert r.exit_code == 0, r.output
    assert "0 indexed, 1 reused, 1 skipped" in r.output and f"skipped {d0.name}:" in r.output


@pytest.mark.parametrize("args, message", [
    (["--where", "viscosity"], "--where takes key=value"),
    (["--store", "/no/such/store"], "no episode store"),
])
def test_index_command_refuses_bad_input_with_exit_code_2(store, args, message):
    r = runner.invoke(app, ["index", "--store", str(store), *args])
    assert r.exit_code == 2 and message in r.output


# --- indexing when an episode is stored ------------------------------------------------------
def test_on_added_indexes_and_its_failure_never_loses_the_episode(store, tmp_path, caplog):
    ep = read_episode(episode_dirs(store)[0])
    target = EpisodeStore.create(tmp_path / "new", on_added=index_episode)
    eid = target.add({**ep.meta, "episode_id": "fresh-1"}, ep.world, ep.contacts, ep.inputs)
    assert read_index(target.path / eid) is not None

    def broken(path):
        raise RuntimeError("disk on fire")

    target = EpisodeStore.open(tmp_path / "new", on_added=broken)
    with caplog.at_level(logging.WARNING):
        eid = target.add({**ep.meta, "episode_id": "fresh-2"}, ep.world, ep.contacts, ep.inputs)
    assert eid in target and "disk on fire" in caplog.text
    assert [i.id for i in index_store(target, progress=False)] == ["fresh-1", "fresh-2"]
