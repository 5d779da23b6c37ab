"""The paper's three queries as printed (syntax repaired for Prolog) on scripted pours."""

import pytest

from taskgames.kb import PAPER_QUERIES, POUR_RULE, KnowledgeBase
from taskgames.timeline.synthetic import scripted_pour


def test_queries_are_the_printed_ones():
    assert PAPER_QUERIES["III-C"] == "occurs(pour(Mug, Pan))"
    assert PAPER_QUERIES["III-D"].startswith("holds_tt(contacts(mug, hand), I, TL), "
                                             "simulator_value_tt(position(mug, Ps), I, TL)")
    assert "holds_tt(tilted_x(mug, pi/6), I1, TL)" in PAPER_QUERIES["IV-A"]
    assert "cooccur(I1, I2)" in PAPER_QUERIES["IV-A"]


def test_iii_c_pour_rule(kb):
    answers = kb.query(PAPER_QUERIES["III-C"], distinct=True)
    # The printed rule is existential and, as the paper says, blind to spilling: mix that
    # ends on the table proves pour(mug, table), mix left in the mug pour(mug, mug).
    assert sorted(a["Pan"] for a in answers if a["Mug"] == "mug") == [
        "mug", "pancake_maker", "table"]
    assert all(a["Mug"] == "mug" for a in answers)
    assert kb.query("occurs(pour(mug, pancake_maker))")
    assert kb.query("occurs(pour(pancake_maker, mug))") == []


def test_iii_c_rule_is_what_proves_the_untilted_pour():
    flat = [scripted_pour(episode_id="flat", tilt_deg=0.0)]
    kb = KnowledgeBase.from_episodes(flat)
    # Detected from physics: no tilt, no pour event.
    assert kb.query("occurs(pour(mug, pancake_maker))") == []
    kb.load_rules(POUR_RULE)
    # The paper's rule only asks: mix in the mug at the begin, part of it in the pan at the end.
    assert kb.query("occurs(pour(mug, pancake_maker))")


def test_iii_d_mug_poses_while_in_contact_with_hand(kb):
    answers = kb.query(PAPER_QUERIES["III-D"])
    assert sorted(a["TL"] for a in answers) == ["ep-a", "ep-b", "ep-flat"]
    for a in answers:
        assert a["I"] == [1.0, 6.5]
        assert len(a["Ps"]) == len(a["Os"]) > 10
        assert a["Ps"][0] == pytest.approx([-0.22, -0.12, 0.75], abs=1e-6)
        assert all(len(p) == 3 for p in a["Ps"]) and all(len(q) == 4 for q in a["Os"])


def test_iv_a_tilted_above_pan_data(kb):
    answers = kb.query(PAPER_QUERIES["IV-A"])
    assert sorted(a["TL"] for a in answers) == ["ep-a", "ep-b"]  # ep-flat never tilts
    for a in answers:
        b, e = a["I1"]
        assert b == pytest.approx(3.0, abs=0.011) and e == pytest.approx(5.0, abs=0.011)
        t, pos, quat, vel, ang_vel, bbox, contacts = a["Data"][0]
        assert t == pytest.approx(b) and pos == pytest.approx([0.0, 0.05, 0.9], abs=1e-5)
        assert len(quat) == 4 and len(bbox) == 2 and "hand" in contacts
        assert all(b - 1e-9 <= row[0] < e for row in a["Data"])
