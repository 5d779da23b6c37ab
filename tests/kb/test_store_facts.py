"""The store's cached facts file: reused while the selection is unchanged, never stale."""

import pytest

from taskgames.kb import KnowledgeBase
from taskgames.kb.store_facts import CACHE_DIR, store_facts
from taskgames.record.episode import write_episode
from taskgames.timeline.synthetic import scripted_pour


def _add(root, i, visc=2):
    ep = scripted_pour(episode_id=f"ep-{i}", trial=i,
                       condition={"viscosity": visc, "container": "mug", "fill_level": None})
    write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)


@pytest.fixture()
def store(tmp_path):
    root = tmp_path / "store"
    root.mkdir()
    for i in range(2):
        _add(root, i, visc=2 + i)
    return root


def test_second_load_hits_the_cache_and_compiles_once(store, tmp_path):
    first = store_facts(store, private_dir=tmp_path)
    assert not first.hit and first.cached and len(first.indexes) == 2
    with KnowledgeBase.from_store(store) as kb:
        a = kb.query("holds_tt(held(hand, mug), I, TL)")
    qlf = first.path.with_suffix(".qlf")
    assert qlf.is_file()
    stamp = qlf.stat().st_mtime_ns
    again = store_facts(store, private_dir=tmp_path)
    assert again.hit and again.path == first.path and not again.indexes
    with KnowledgeBase.from_store(store) as kb:
        assert kb.query("holds_tt(held(hand, mug), I, TL)") == a and len(kb) == 2
        assert kb.n_facts is None
    assert qlf.stat().st_mtime_ns >= stamp and first.path.with_suffix(".qlf").is_file()


def test_new_episode_and_where_give_other_facts(store, tmp_path):
    first = store_facts(store, private_dir=tmp_path)
    _add(store, 2)
    grown = store_facts(store, private_dir=tmp_path)
    assert grown.path != first.path and sorted(grown.sources) == ["ep-0", "ep-1", "ep-2"]
    only = store_facts(store, where={"viscosity": "3"}, private_dir=tmp_path)
    assert sorted(only.sources) == ["ep-1"]
    with KnowledgeBase.from_store(store, where={"viscosity": "3"}) as kb:
        assert kb.query("timeline(TL)") == [{"TL": "ep-1"}]


def test_a_stale_index_is_never_served(store, tmp_path):
    from taskgames.timeline.config import TimelineConfig

    first = store_facts(store, private_dir=tmp_path)
    other = store_facts(store, config=TimelineConfig(eps=2e-4), private_dir=tmp_path)
    assert not other.hit and other.path != first.path and len(other.indexes) == 2
    with KnowledgeBase.from_store(store, config=TimelineConfig(eps=2e-4)) as kb:
        assert kb.query("eps(E)") == [{"E": 2e-4}]


def test_cache_is_bounded(store, tmp_path):
    for visc in range(12):
        store_facts(store, where={"viscosity": str(visc)}, private_dir=tmp_path)
    assert len(list((store / CACHE_DIR).glob("*.pl"))) <= 8


def test_full_timelines_save_their_indexes(store, tmp_path):
    from taskgames.timeline.index import index_store_report

    with KnowledgeBase.from_store(store, timelines=True) as kb:
        assert len(kb.timelines) == 2
    rep = index_store_report(store, progress=False)
    assert rep.built == [] and sorted(rep.reused) == ["ep-0", "ep-1"]


def test_a_relative_store_path(store, monkeypatch):
    # The worker runs in "/", so the facts file must be named absolutely.
    monkeypatch.chdir(store.parent)
    with KnowledgeBase.from_store(store.name) as kb:
        assert len(kb.query("timeline(TL)")) == 2


def test_the_selection_memo_sees_every_change(store, tmp_path):
    import json as _json

    first = store_facts(store, private_dir=tmp_path)
    memo = store / CACHE_DIR / "selection.json"
    assert sorted(_json.loads(memo.read_text())["episodes"]) == ["ep-0", "ep-1"]
    assert store_facts(store, private_dir=tmp_path).hit
    meta = store / "ep-1" / "meta.json"
    meta.write_text(meta.read_text().replace('"trial": 1', '"trial": 7'))
    changed = store_facts(store, private_dir=tmp_path)  # re-indexed: its stamp changed
    assert not changed.hit and changed.path != first.path
    meta.write_text("{ broken")
    broken = store_facts(store, private_dir=tmp_path)
    assert sorted(broken.sources) == ["ep-0"] and broken.skipped[0][0] == "ep-1"


def test_stale_leftovers_in_the_cache_are_removed(store, tmp_path):
    import os
    import time

    store_facts(store, private_dir=tmp_path)
    cache = store / CACHE_DIR
    old, new = cache / ".abc.123.pl", cache / ".abc.456.tmp"
    old.write_text("x")
    new.write_text("y")
    os.utime(old, (time.time() - 7200, time.time() - 7200))
    store_facts(store, where={"viscosity": "2"}, private_dir=tmp_path)
    assert not old.exists() and new.exists()
