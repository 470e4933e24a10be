"""Operations fired by triggers, after HOOMD-blue's operations and triggers.

The simulation's clock is the number ``k`` of completed fluid periods (an integer, so triggers never drift).
After each fluid period the simulation asks every operation's trigger whether it fires at ``k`` and, if so,
calls ``operation.act(simulation)`` in the order the operations were added.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Periodic:
    """Fires every ``period`` fluid periods, at k = phase, phase + period, ..."""

    period: int
    phase: int = 0

    def __post_init__(self):
        if self.period < 1:
            raise ValueError(f"Periodic trigger: period must be >= 1 (got {self.period})")

    def __call__(self, k: int) -> bool:
        return k >= self.phase and (k - self.phase) % self.period == 0


def periods_in(duration: float, fluid_period: float) -> int:
    """Number of whole fluid periods in ``duration`` (s), at least 1."""
    return max(1, int(round(duration / fluid_period)))


class Operation:
    """Something done to a simulation when its trigger fires. Subclasses implement :meth:`act`."""

    trigger: Periodic = Periodic(1)

    def act(self, simulation) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def finish(self, simulation) -> None:
        """Called once when a run stops (normally or not)."""
