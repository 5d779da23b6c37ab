"""The knowledge base: timelines as facts in SWI-Prolog, queried sandboxed (docs/timelines.md)."""

from taskgames.kb.errors import QueryError
from taskgames.kb.knowledge_base import KnowledgeBase, iter_store, matches
from taskgames.kb.paper import PAPER_QUERIES, POUR_RULE

__all__ = ["KnowledgeBase", "PAPER_QUERIES", "POUR_RULE", "QueryError", "iter_store", "matches"]
