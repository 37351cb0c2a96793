"""Communication-range task: relay points ``(x, y, z, r)`` that keep a team connected (Fig. 1c).

Choices: each relay point must be occupied by one robot, which parks there and relays with
radio range ``r`` (m). A robot holds at most one relay (task rule; a second makes the part
unacceptable), so R must be at least the number of relays; other robots get empty parts.
Points above the ground (z > 0) need the ``fly`` skill. Two relays are linked when their
distance is at most min(r_a, r_b); the task rejects relay sets whose link graph is not
connected, since they could not keep the team connected. dim(T_i) = number of relays held;
reward = ``value_per_relay`` each; travel = 3-D distance from the robot (at z = 0).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components

from agents.utility import PartStats
from common.checks import finite_rows
from negotiation.task import DiscreteTask, _check_parties

__all__ = ["CommRangeTask"]


class CommRangeTask(DiscreteTask):
    """Relay points ``[[x, y, z, r], ...]`` (m)."""

    type = "comm_range"
    dim_unit = "relays"

    def __init__(self, relays, *, value_per_relay: float = 10.0, deadline_s: float | None = None,
                 horizon_s: float | None = None) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        a = finite_rows("relays", relays, "[x, y, z, r]", width=4)
        if np.any(a[:, 2] < 0) or np.any(a[:, 3] <= 0):
            raise ValueError("relays need z >= 0 and range r > 0")
        d = np.linalg.norm(a[:, None, :3] - a[None, :, :3], axis=2)
        link = d <= np.minimum(a[:, None, 3], a[None, :, 3])
        n_comp, _ = connected_components(link, directed=False)
        if n_comp != 1:
            raise ValueError(f"relay points must form one connected network (distance <= min range), got {n_comp} groups")
        if not (np.isfinite(value_per_relay) and value_per_relay > 0):
            raise ValueError(f"value_per_relay must be finite and > 0, got {value_per_relay}")
        self.relays = a
        self.value_per_relay = float(value_per_relay)
        self._weights = np.ones(len(a))

    def n_params(self, R: int) -> int:
        R = _check_parties(R)
        if R < self.n_items:
            raise ValueError(f"comm_range with {self.n_items} relays needs at least {self.n_items} robots, got {R}")
        return self.n_items

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        own = self.owners(X, R) == i
        n = own.sum(axis=1).astype(float)
        d = np.sqrt((self.relays[:, 0] - position[0]) ** 2 + (self.relays[:, 1] - position[1]) ** 2 + self.relays[:, 2] ** 2)
        zero = np.zeros(len(own))
        travel = np.where(own, d[None, :], 0.0).sum(axis=1)
        return PartStats(dim=n, reward=self.value_per_relay * n, travel_m=travel, path_m=zero, sweep_m2=zero,
                         feasible=n <= 1, requires={"fly": (own & (self.relays[None, :, 2] > 0)).any(axis=1)})

    def to_json(self) -> dict:
        return {**super().to_json(), "relays": self.relays.tolist(), "value_per_relay": self.value_per_relay}
