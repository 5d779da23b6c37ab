"""Events detected from the fluents: grasp, release, pour and spill.

Nobody logs pouring; it is read off the particles' ``in`` intervals:

* a particle *leaves* container C at the end of one of its ``in(P, C)`` intervals (before the
  timeline's end);
* it *arrives* at the first region (another container, the maker's plate, the table) whose
  ``in`` interval begins at or after it left;
* ``pour(C, T)``: particles that left C while C was tilted more than ``pour_min_tilt`` and
  arrived in T (a container or a surface, not the table). Transfers closer than ``event_gap``
  form one event; its interval runs from the first particle out to the last arrival;
* ``spill(C, S)``: particles that left C and end the episode on the table (``S = table``) or
  below it (``S = floor``), or anywhere but a container or plate (``S = table``): the interval
  runs from the first of them leaving C to the last of them reaching its final place.
"""

from __future__ import annotations

import numpy as np

from taskgames.timeline.config import TimelineConfig
from taskgames.timeline.intervals import IntervalSet
from taskgames.timeline.states import EpisodeStates

Key = tuple[str, ...]


def grasp_release(held: dict[Key, IntervalSet], t_begin: float, t_end: float, eps: float
                  ) -> dict[Key, IntervalSet]:
    """``grasp(H, O)`` at the begin of each ``held`` interval (not one already held at the
    first state) and ``release(H, O)`` at its end (not one still held at the last state); both
    are point intervals ``[t, t]``."""
    out: dict[Key, IntervalSet] = {}
    for (_, h, o), iv in held.items():
        b = iv.begins[iv.begins > t_begin + eps]
        e = iv.ends[iv.ends < t_end - eps]
        if b.size:
            out[("grasp", h, o)] = IntervalSet._raw(b.copy(), b.copy())
        if e.size:
            out[("release", h, o)] = IntervalSet._raw(e.copy(), e.copy())
    return out


def _cluster(starts: np.ndarray, stops: np.ndarray, gap: float) -> IntervalSet:
    order = np.argsort(starts)
    s, e = starts[order], stops[order]
    bs, es = [], []
    cur_b, cur_e = s[0], e[0]
    for b, x in zip(s[1:].tolist(), e[1:].tolist(), strict=True):
        if b <= cur_e + gap:
            cur_e = max(cur_e, x)
        else:
            bs.append(cur_b)
            es.append(cur_e)
            cur_b, cur_e = b, x
    bs.append(cur_b)
    es.append(cur_e)
    return IntervalSet._raw(np.array(bs, float), np.array(es, float))


def pour_spill(st: EpisodeStates, cfg: TimelineConfig, fluents: dict[Key, IntervalSet],
               tilts: dict[str, tuple[np.ndarray, np.ndarray]], final_region: dict[str, str]
               ) -> dict[Key, IntervalSet]:
    """``pour(C, T)`` and ``spill(C, S)`` events (see the module docstring).

    Parameters
    ----------
    final_region : dict particle -> region name, or '' when the particle ends in no region
    """
    containers = st.names_of_type("container")
    table = {n for n in st.names_of_type("furniture")}
    tops = [float(st.objects[t]["top"]) for t in table if "top" in st.objects[t]]
    by_particle: dict[str, list[tuple[float, float, str]]] = {}
    for key, iv in fluents.items():
        if key[0] == "in" and st.objects.get(key[1], {}).get("type") == "particle":
            lst = by_particle.setdefault(key[1], [])
            lst.extend((b, e, key[2]) for b, e in zip(iv.begins.tolist(), iv.ends.tolist(),
                                                      strict=True))
    pours: dict[tuple[str, str], list[tuple[float, float]]] = {}
    spills: dict[tuple[str, str], list[tuple[float, float]]] = {}
    eps = cfg.eps
    for p, ivs in by_particle.items():
        ivs.sort()
        final = final_region.get(p, "")
        for k, (_b, e, region) in enumerate(ivs):
            if region not in containers or e >= st.t_end - eps:
                continue
            nxt = next(((b2, e2, r2) for b2, e2, r2 in ivs[k + 1:]
                        if b2 >= e - eps and r2 != region), None)
            t_times, t_angles = tilts[region]
            i = max(int(np.searchsorted(t_times, e, side="right")) - 1, 0)
            # The tilt just before leaving: the state holding at e may already be the next.
            j = max(int(np.searchsorted(t_times, e - eps, side="right")) - 1, 0)
            tilt = max(t_angles[i], t_angles[j])
            if nxt is not None and nxt[2] not in table and tilt > cfg.pour_min_tilt:
                pours.setdefault((region, nxt[2]), []).append((e, nxt[0]))
        leaves = [(e, region) for _b, e, region in ivs
                  if region in containers and e < st.t_end - eps]
        if leaves and (final in table or final == ""):
            e, region = max(leaves)
            # Arrival at the final place: the begin of the last interval in its region, or
            # the particle's last state change when it ends in no region.
            if final:
                arrive = max(x[0] for x in ivs if x[2] == final)
            else:
                arrive = float(st.time[st.slices[p]][-1])
            z = float(st.arrays.take("pos", np.array([st.slices[p].stop - 1]))[0, 2])
            if tops and z < min(tops) - cfg.table_band:
                surface = "floor"
            else:
                surface = final or (sorted(table)[0] if table else "floor")
            spills.setdefault((region, surface), []).append((e, max(arrive, e)))
    out: dict[Key, IntervalSet] = {}
    for name, groups in (("pour", pours), ("spill", spills)):
        for (c, t), lst in groups.items():
            arr = np.array(lst, float)
            out[(name, c, t)] = _cluster(arr[:, 0], arr[:, 1], cfg.event_gap)
    return out
