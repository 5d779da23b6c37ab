"""The paper's three queries, read from ``kb/examples/paper_queries.pl``."""

from __future__ import annotations

from pathlib import Path

EXAMPLES = Path(__file__).with_name("examples")
POUR_RULE = EXAMPLES / "pour_rule.pl"


def _queries() -> dict[str, str]:
    out = {}
    for line in (EXAMPLES / "paper_queries.pl").read_text(encoding="utf-8").splitlines():
        if line.startswith("?-"):
            out[("III-C", "III-D", "IV-A")[len(out)]] = line[2:].strip().rstrip(".")
    return out


PAPER_QUERIES: dict[str, str] = _queries()
"""``{"III-C": goal, "III-D": goal, "IV-A": goal}``; III-C needs ``POUR_RULE`` loaded."""
