"""A store written by someone else: hostile timeline.json / index files met by the readers
that fill in answers by reference (``read_rows_head``, ``read_body_series``). Each gives
None and one warning naming the file, never a traceback, and the other episodes still answer.
"""

import json
import logging
import shutil

import pytest

from taskgames.kb import PAPER_QUERIES, KnowledgeBase
from taskgames.timeline.index import index_store
from taskgames.timeline.index_files import (
    BODIES_FILE,
    INDEX_FILE,
    read_body_series,
    read_rows_head,
)
from tests.kb.conftest import write_pours


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = write_pours(tmp_path_factory.mktemp("store"))
    index_store(root)
    return root


def _edit_info(d, **changes):
    info = json.loads((d / INDEX_FILE).read_text())
    info.update(changes)
    (d / INDEX_FILE).write_text(json.dumps(info))


HOSTILE = {
    "bodies not a list": lambda d: _edit_info(d, bodies=7),
    "bodies of other types": lambda d: _edit_info(d, bodies=[{"a": 1}, None]),
    "stamp a list": lambda d: _edit_info(d, stamp=["x"]),
    "config with unknown keys": lambda d: _edit_info(d, config={"__class__": "os.system"}),
    "timeline.json not JSON": lambda d: (d / INDEX_FILE).write_bytes(b"\xff{" * 1000),
    "timeline.json a folder": lambda d: ((d / INDEX_FILE).unlink(), (d / INDEX_FILE).mkdir()),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_head_is_none_with_a_warning(store, tmp_path, caplog, case):
    d = tmp_path / "ep-0"
    shutil.copytree(store / "ep-0", d)
    HOSTILE[case](d)
    with caplog.at_level(logging.WARNING):
        assert read_rows_head(d) is None
    assert any(str(d) in r.getMessage() for r in caplog.records)


def test_a_body_name_that_is_a_path_reads_nothing_outside(store, tmp_path, caplog):
    d = tmp_path / "ep-0"
    shutil.copytree(store / "ep-0", d)
    stamp = read_rows_head(d).stamp
    with caplog.at_level(logging.WARNING):
        assert read_body_series(d, "../../../etc/passwd", stamp) is None


def test_another_episodes_bodies_file_is_refused(store, tmp_path, caplog):
    d = tmp_path / "ep-0"
    shutil.copytree(store / "ep-0", d)
    shutil.copy(store / "ep-1" / BODIES_FILE, d / BODIES_FILE)  # valid Parquet, other stamp
    with caplog.at_level(logging.WARNING):
        assert read_body_series(d, "mug", read_rows_head(d).stamp) is None
    assert any(str(d / BODIES_FILE) in r.getMessage() for r in caplog.records)


def test_a_store_with_a_hostile_head_still_answers_for_the_others(store, tmp_path):
    root = tmp_path / "s"
    shutil.copytree(store, root)
    with KnowledgeBase.from_store(root) as kb:
        want = kb.query(PAPER_QUERIES["III-D"], timeout=60)
    HOSTILE["bodies not a list"](root / "ep-1")
    with KnowledgeBase.from_store(root) as kb:
        got = kb.query(PAPER_QUERIES["III-D"], timeout=60)
    assert {a["TL"] for a in got} <= {a["TL"] for a in want}
    assert {a["TL"] for a in got if a["TL"] != "ep-1"} == {a["TL"] for a in want} - {"ep-1"}
