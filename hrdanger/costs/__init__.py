"""World-frame edge costs in bulk (method §5, §7): ``cost = |b - a| (1 + PDI)``.

One call costs ``E`` segments against ``H`` humans: each segment is moved into each human's
frame, gated by that human's future region, and the per-human dangers are combined by one of
three named rules (:data:`COMBINE`). Eager (concrete) calls gate every pair first and evaluate
only the gated ones, in fixed-size chunks, so a planner whose edge count changes every step
compiles a bounded set of kernels (all of them up front with :func:`warm_up`); under
``jit``/``grad`` and for sharded inputs one dense kernel runs. The design and its measurements:
``docs/engine.md``.

- :mod:`~hrdanger.costs.kernels`: the pure jitted kernels (dense, gate, group, direct);
- :mod:`~hrdanger.costs.schedule`: the host side (:func:`edge_costs`, chunk plans, sort,
  gather, dispatch, :func:`warm_up`);
- :mod:`~hrdanger.costs.cache`: :class:`EdgeCostCache`, what a caller's repeated calls share.
"""

from hrdanger.costs.cache import EdgeCostCache
from hrdanger.costs.kernels import COMBINE
from hrdanger.costs.schedule import PendingCosts, edge_costs, edge_costs_start, warm_up
from hrdanger.danger import union_probability
from hrdanger.numerics import bucket_size

__all__ = [
    "COMBINE",
    "EdgeCostCache",
    "PendingCosts",
    "bucket_size",
    "edge_costs",
    "edge_costs_start",
    "union_probability",
    "warm_up",
]
