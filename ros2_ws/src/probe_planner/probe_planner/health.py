"""The planner node's health for ``/diagnostics`` (no ROS; docs/planner-node.md, "Health").

One status, ``<node>: planner``: graphs held in memory, where the graphs of the requests
came from (memory and disk cache are hits, a build is a miss), the last and the 95th
percentile of the query time (the search of a request, the graph's loading excluded),
requests served and refused. Levels: ERROR when the last request failed with an internal
error; WARN when the p95 query time exceeds :data:`QUERY_P95_WARN_S`; else OK (a refused
request, NO_PATH or a bad mesh, is the service working: counted, not a fault).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from probe_common.health import DurationWindow, HealthStatus, Level

__all__ = ["QUERY_P95_WARN_S", "PlannerHealth"]

#: WARN above this 95th percentile of the query time [s].
QUERY_P95_WARN_S = 5.0


@dataclass
class PlannerHealth:
    """What the planner node counts for its status (one writer: the ``/plan`` callback)."""

    queries: DurationWindow = field(default_factory=lambda: DurationWindow(100))
    requests: int = 0
    refused: int = 0
    cache_hits: int = 0
    builds: int = 0
    last_error_code: str = ""

    def record(
        self, *, success: bool, error_code: str, query_s: float | None, graph_built: bool | None
    ) -> None:
        """Count one request: its outcome, its search time [s] (None: no search ran) and
        whether its graph was built (None: no graph was needed)."""
        self.requests += 1
        if not success:
            self.refused += 1
        self.last_error_code = error_code
        if query_s is not None:
            self.queries.add(query_s)
        if graph_built is True:
            self.builds += 1
        elif graph_built is False:
            self.cache_hits += 1

    def status(self, name: str, hardware_id: str, graphs_loaded: int) -> HealthStatus:
        """The node's status now."""
        p95 = self.queries.percentile(95)
        last = self.queries.last()
        values = {
            "graphs_loaded": graphs_loaded,
            "cache_hits": self.cache_hits,
            "graph_builds": self.builds,
            "requests": self.requests,
            "requests_refused": self.refused,
            "last_query_s": last,
            "p95_query_s": p95,
            "last_error_code": self.last_error_code,
        }
        if self.last_error_code == "INTERNAL":
            return HealthStatus.of(
                name, hardware_id, Level.ERROR, "the last request failed (INTERNAL)", values
            )
        if not math.isnan(p95) and p95 > QUERY_P95_WARN_S:
            return HealthStatus.of(
                name, hardware_id, Level.WARN, f"slow queries: p95 {p95:.1f} s", values
            )
        return HealthStatus.of(
            name,
            hardware_id,
            Level.OK,
            f"{graphs_loaded} graph(s) loaded, {self.requests} request(s), {self.refused} refused",
            values,
        )
