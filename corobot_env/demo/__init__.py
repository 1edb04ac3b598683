"""``corobot demo``: the thesis closed loop (Singh 2015, ch. 6.3) on the shipped campus.

The receding-horizon tree search + PI waypoint controller
(:class:`~corobot_env.baselines.rhc_policy.RHCPolicy`, thesis settings Np = 4, Nc = 2, d = 1 m,
φh = 90°, Δφh = 15°) drives ``Corobot-RHC-v0`` from A to B of the ``thesis`` suite through the
project's evaluation loop; the demo writes a summary measured from the truth and figures like
the thesis's Figs. 6.3.2–6.3.3.

- :mod:`~corobot_env.demo.config`: :class:`DemoConfig` (what runs, validated).
- :mod:`~corobot_env.demo.run`: :func:`run_demo` (env, context, episode, outputs).
- :mod:`~corobot_env.demo.priors`: the prior map handed to the planner.
- :mod:`~corobot_env.demo.trace`: :class:`TracingPolicy` and :class:`DemoTrace`.
- :mod:`~corobot_env.demo.summary`: ``summary.json`` and the printed report.
- :mod:`~corobot_env.demo.figures`: the PNG figures and the GIF.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from corobot_env.core.lazy import lazy_exports
from corobot_env.demo.errors import DemoError

if TYPE_CHECKING:
    from corobot_env.demo.config import DemoConfig
    from corobot_env.demo.run import DemoResult, run_demo
    from corobot_env.demo.summary import report_lines
    from corobot_env.demo.trace import DemoTrace, TracingPolicy

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "DemoConfig",
    "DemoError",
    "DemoResult",
    "DemoTrace",
    "TracingPolicy",
    "report_lines",
    "run_demo",
]
