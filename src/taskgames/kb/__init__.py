"""The knowledge base: timelines as facts in SWI-Prolog, queried sandboxed (docs/timelines.md).

``KnowledgeBase`` (and the store helpers) are imported on first use, so that a one-query
command can start its query worker (kb/isolated.py ``prestart``) before it pays for
importing pyarrow and the timeline code.
"""

from __future__ import annotations

import importlib
from typing import Any

from taskgames.kb.errors import QueryError
from taskgames.kb.paper import PAPER_QUERIES, POUR_RULE

_LAZY = {
    "KnowledgeBase": "taskgames.kb.knowledge_base",
    "iter_store": "taskgames.timeline.store",
    "matches": "taskgames.timeline.store",
}

__all__ = ["KnowledgeBase", "PAPER_QUERIES", "POUR_RULE", "QueryError", "iter_store", "matches"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'taskgames.kb' has no attribute {name!r}")
