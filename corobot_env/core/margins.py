"""Clearance margins shared by the worlds, the planners and the benchmark, defined once.

The thesis planner keeps every planned point ``d_s`` beyond the robot's footprint from the
terrain surface (Singh 2015, ch. 4.2). The suites prove their
scenarios at the same margin, the RHC planner defaults to it and the benchmark's
``unsafe_time_frac`` counts time spent closer than it, so a scenario that a suite calls
reachable is reachable for a planner that keeps the thesis margin.

>>> SAFETY_DISTANCE_M
0.2
"""

from __future__ import annotations

#: d_s: clearance kept beyond the footprint's circumscribed radius, m (the thesis's value).
SAFETY_DISTANCE_M = 0.2
