"""Rows by reference read one body's series per timeline and keep it by bytes (issue 13):
the answers are those sent as text, a second run reads no index file, the cache stays within
its budget over many timelines, and a damaged file costs its episode's rows only (a warning
naming it, once)."""

import logging
import os
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import taskgames.kb.body_rows as body_rows
import taskgames.kb.knowledge_base as kbmod
from taskgames.kb import PAPER_QUERIES, KnowledgeBase
from taskgames.kb.answers import KEY
from taskgames.timeline.index import index_store, read_index
from taskgames.timeline.index_files import (
    BODIES_FILE,
    INDEX_FILES,
    INTERVALS_FILE,
    read_body_series,
    read_rows_head,
)
from tests.kb.conftest import write_pours

GOALS = [PAPER_QUERIES["III-D"], PAPER_QUERIES["IV-A"],
         # two bodies of one timeline, and every function
         "simulator_value_tt(data(hand, D), I, TL), simulator_value_tt(bbox(mug, B), I, TL), "
         "simulator_value_tt(lin_vel(mug, V), I, TL), simulator_value_tt(ang_vel(hand, W), I, TL)"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = write_pours(tmp_path_factory.mktemp("store"))
    index_store(root)
    return root


@pytest.fixture(scope="module")
def as_text(store):
    with KnowledgeBase.from_store(store, rows_by_reference=False) as kb:
        return {g: kb.query(g) for g in GOALS}


def _counting(monkeypatch):
    """Count the calls of the cache's two readers (the real ones run)."""
    calls = []
    for name in ("read_rows_head", "read_body_series"):
        real = getattr(body_rows, name)
        monkeypatch.setattr(body_rows, name,
                            lambda *a, _real=real, _name=name: calls.append((_name, a[:2]))
                            or _real(*a))
    return calls


def test_one_body_read_is_the_full_index_series_bit_for_bit(store):
    for d in sorted(store.glob("ep-*")):
        full, head = read_index(d), read_rows_head(d)
        assert head.bodies == full.bodies and head.stamp == full.stamp and not head.series
        want = {k: v for k, v in full.fluents.items()
                if k[0] == "contacts" and k[1] in full.bodies and k[2] in full.bodies}
        assert list(head.fluents) == list(want) and want
        for k, iv in want.items():
            assert np.array_equal(head.fluents[k].begins, iv.begins)
            assert np.array_equal(head.fluents[k].ends, iv.ends)
        for b in full.bodies:
            t, v = read_body_series(d, b, head.stamp)
            assert t.dtype == v.dtype == np.float64 and v.flags.c_contiguous
            assert t.tobytes() == full.series[b][0].tobytes()
            assert v.tobytes() == full.series[b][1].tobytes()


def test_answers_by_reference_equal_answers_as_text_and_a_second_run_reads_nothing(
        store, as_text, monkeypatch, tmp_path):
    monkeypatch.setattr(kbmod, "KEEP_INDEXES", 1)  # views are remade from the held heads
    calls = _counting(monkeypatch)
    with KnowledgeBase.from_store(store) as kb:
        assert kb._refs() and not kb.indexes
        for g in GOALS:
            assert kb.query(g) == as_text[g] and as_text[g]
        tls = {a["TL"] for a in as_text[GOALS[0]]}
        assert len(tls) == 3
        # One head per timeline and one series per (timeline, body) asked: mug and hand.
        assert sorted(calls) == sorted(
            [("read_rows_head", (store / t,)) for t in tls]
            + [("read_body_series", (store / t, b)) for t in tls for b in ("mug", "hand")])
        reads = kb.body_rows.reads
        assert reads == len(calls) and kb.body_rows.nbytes <= kb.body_rows.budget
        # Without the index files on disk the second runs answer the same: nothing was read.
        for t in tls:
            for name in INDEX_FILES:
                (tmp_path / t).mkdir(exist_ok=True)
                shutil.move(store / t / name, tmp_path / t / name)
        try:
            for g in GOALS:
                assert kb.query(g) == as_text[g]
        finally:
            for t in tls:
                for name in INDEX_FILES:
                    shutil.move(tmp_path / t / name, store / t / name)
        assert kb.body_rows.reads == reads and len(calls) == reads
        assert len(kb) == 3 and kb.ids == ["ep-0", "ep-1", "ep-2"]  # not the indexes held


def test_kb_indexes_read_series_on_demand(store):
    with KnowledgeBase.from_store(store) as kb:
        view = kb.indexes["ep-1"]
        assert kb.body_rows.reads == 1 and "mug" in view.series and "nothing" not in view.series
        full = read_index(store / "ep-1")
        seg, want = view.segment("mug", (1.0, 6.5)), full.segment("mug", (1.0, 6.5))
        assert np.array_equal(seg.times, want.times) and np.array_equal(seg.pos, want.pos)
        assert kb.body_rows.reads == 2 and set(view.series) == set(full.bodies)
        with pytest.raises(KeyError):
            view.series["nothing"]


def test_the_cache_stays_within_its_budget_over_many_timelines(store):
    # 60 timelines (the three folders under twenty ids each), a budget of about three series.
    folders = sorted(store.glob("ep-*"))
    episodes = {f"tl-{i}": folders[i % 3] for i in range(60)}
    one = body_rows._nbytes(read_body_series(folders[0], "mug", read_rows_head(folders[0]).stamp))
    cache = body_rows.BodyRows(episodes, budget=3 * one)
    assert cache.budget == 3 * one
    for _ in range(2):
        for tl in episodes:
            for b in ("mug", "hand"):
                t, v = cache.series(tl, b)
                assert t.size == v.shape[0] > 10 and v.shape[1] == 19
                assert 0 < cache.nbytes <= cache.budget
                assert cache.nbytes == sum(s for _, s in cache._items.values())
    assert 2 <= len(cache) < 10 and cache.reads == 2 * 60 * 3  # LRU: no hits at this budget
    roomy = body_rows.BodyRows(episodes, budget=200 * one)
    for _ in range(2):
        for tl in episodes:
            roomy.series(tl, "mug")
    assert roomy.reads == 2 * 60 and len(roomy) == 120 and roomy.nbytes <= roomy.budget
    assert body_rows.default_budget(10_000) == 10_000 * body_rows.BYTES_PER_EPISODE


def test_a_tiny_budget_changes_no_answer(store, as_text):
    with KnowledgeBase.from_store(store, rows_cache_bytes=50_000) as kb:
        assert kb.body_rows.budget == 50_000
        for g in GOALS:
            assert kb.query(g) == as_text[g]
            assert kb.body_rows.nbytes <= 50_000


def _damage_garbage(p):
    p.write_bytes(b"not parquet at all")


def _damage_stamp(p):
    t = pq.read_table(p)
    pq.write_table(t.replace_schema_metadata({b"taskgames.index.stamp": b"another"}), p)


def _damage_no_mug(p):
    t = pq.read_table(p)
    pq.write_table(t.filter(pa.array(np.asarray(t.column("body").to_pylist()) != "mug")), p)


def _damage_columns(p):
    pq.write_table(pq.read_table(p).drop_columns(["time"]), p)


def _warned(caplog, path) -> int:
    return sum(str(path) in r.getMessage() for r in caplog.records
               if r.levelno == logging.WARNING)


@pytest.mark.parametrize("damage", [_damage_garbage, _damage_stamp, _damage_no_mug,
                                    _damage_columns])
def test_a_damaged_file_gives_a_warning_and_none(store, tmp_path, caplog, damage):
    d = tmp_path / "ep-0"
    shutil.copytree(store / "ep-0", d)
    head = read_rows_head(d)
    assert read_body_series(d, "hand", head.stamp) is not None
    damage(d / BODIES_FILE)
    with caplog.at_level(logging.WARNING):
        assert read_body_series(d, "mug", head.stamp) is None
    assert _warned(caplog, d / BODIES_FILE) == 1
    if damage is not _damage_no_mug:
        caplog.clear()
        (damage if damage is not _damage_columns else _damage_garbage)(d / INTERVALS_FILE)
        with caplog.at_level(logging.WARNING):
            assert read_rows_head(d) is None
        assert _warned(caplog, d / INTERVALS_FILE) == 1


def test_a_damaged_bodies_file_costs_only_its_episode(store, as_text, tmp_path, caplog):
    root = tmp_path / "store"
    shutil.copytree(store, root)
    goal = PAPER_QUERIES["III-D"]
    bad = root / "ep-1" / BODIES_FILE
    good = bad.read_bytes()
    with KnowledgeBase.from_store(root) as kb:
        bad.write_bytes(good[: len(good) // 2])  # cut short after the facts were loaded
        with caplog.at_level(logging.WARNING):
            out = kb.query(goal)
        assert [a["TL"] for a in out] == [a["TL"] for a in as_text[goal]]
        for got, want in zip(out, as_text[goal], strict=True):
            if got["TL"] == "ep-1":
                assert KEY in got["Ps"] and KEY in got["Os"]  # left as references
            else:
                assert got == want
        assert _warned(caplog, bad) == 1  # once for the two references to it
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            assert kb.query(goal) == out
        assert _warned(caplog, bad) == 0  # the same damaged file is not read again
        bad.write_bytes(good)
        st = bad.stat()
        os.utime(bad, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
        assert kb.query(goal) == as_text[goal]  # repaired: read again
