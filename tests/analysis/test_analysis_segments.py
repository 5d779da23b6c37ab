import numpy as np
import pytest

from taskgames.analysis.segments import cut_segments


def test_cut_segments_sample_and_hold():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    v = np.arange(5.0)[:, None] * [1.0, 0.0, 0.0]
    segs = cut_segments("ep", t, v, [(0.5, 2.5), (3.0, 3.0), (-1.0, 0.2), (9, 10)])
    assert len(segs) == 3
    eid, st, sv = segs[0]
    assert eid == "ep"
    assert np.allclose(st, [0.5, 1.0, 2.0, 2.5])
    assert np.allclose(sv[:, 0], [0, 1, 2, 2])  # the row at 0.0 holds at 0.5, row 2 until 2.5
    assert np.allclose(segs[1][1], [3.0]) and segs[1][2][0, 0] == 3
    assert np.allclose(segs[2][1], [0.0, 0.2])  # clipped to the first row
    tail = cut_segments("ep", t, v, [(3.5, 7.0)])[0]
    assert np.allclose(tail[1], [3.5, 4.0]) and np.allclose(tail[2][:, 0], [3, 4])
    assert len(cut_segments("ep", t, v, [(0.5, 2.5), (3.0, 3.1)], min_duration=0.5)) == 1


def test_cut_segments_errors():
    t = np.array([0.0, 1.0])
    v = np.zeros((2, 3))
    with pytest.raises(ValueError, match="ends before it begins"):
        cut_segments("e", t, v, [(2.0, 1.0)])
    with pytest.raises(ValueError, match="interval 0"):
        cut_segments("e", t, v, [5.0])
    with pytest.raises(ValueError, match="rows"):
        cut_segments("e", t, v[:1], [(0, 1)])
    with pytest.raises(ValueError, match="non-decreasing"):
        cut_segments("e", t[::-1], v, [(0, 1)])
    assert cut_segments("e", [], np.zeros((0, 3)), [(0, 1)]) == []
