"""Timelines: an episode's fluents and events as maximal time intervals (numpy).

See docs/timelines.md for the definitions, thresholds and the endpoint convention.
"""

from taskgames.timeline.config import TimelineConfig
from taskgames.timeline.intervals import DEFAULT_EPS, Interval, IntervalSet
from taskgames.timeline.relations import ALLEN_RELATIONS, allen_relation, cooccur
from taskgames.timeline.timeline import Timeline, build_timeline, select_segments

__all__ = ["ALLEN_RELATIONS", "DEFAULT_EPS", "Interval", "IntervalSet", "Timeline",
           "TimelineConfig", "allen_relation", "build_timeline", "cooccur", "select_segments"]
