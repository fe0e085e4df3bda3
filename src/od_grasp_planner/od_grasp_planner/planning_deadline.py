"""Planning deadlines: a request that must be answered by a point in time.

A Deadline is an instant on ``time.monotonic()`` (seconds), or none. The planner checks it
between its steps: pipeline.plan_table before each stage (candidates, obstruction, order,
configuration), with the order search's budget capped at the time left, and between the trials
of configuration planning, which sees its candidates through CandidatesUntil (iteration stops
once the deadline has passed, so the trial loop ends between two trials; a trial already started,
bounded by its planning_check_budget of collision checks, runs to its end). sequence_planning.plan_sequence passes it to
each step. A plan cut by its deadline has code ErrorCode.DEADLINE_PASSED.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Deadline:
    """``at_s``: the instant on time.monotonic(), seconds; None: no deadline."""

    at_s: float | None = None

    @classmethod
    def after(cls, seconds: float) -> Deadline:
        """The deadline ``seconds`` from now (may be in the past when negative)."""
        return cls(time.monotonic() + float(seconds))

    def remaining_s(self) -> float:
        """Seconds left (negative once passed; inf without a deadline)."""
        return math.inf if self.at_s is None else self.at_s - time.monotonic()

    def passed(self) -> bool:
        return self.at_s is not None and time.monotonic() >= self.at_s

    def cap_s(self, budget_s: float, floor_s: float = 1e-3) -> float:
        """``budget_s`` limited to the time left, at least ``floor_s`` (a budget must be positive)."""
        return max(floor_s, min(budget_s, self.remaining_s()))


NO_DEADLINE = Deadline()


class CandidatesUntil(list[T]):
    """A list whose iteration stops once ``deadline`` has passed (``stopped`` is then true).

    Length, truth and indexing see every item; only ``for item in ...`` (and enumerate) is cut, at
    the first item reached after the deadline: the trial loop that iterates it ends between trials.
    """

    def __init__(self, items: Iterable[T], deadline: Deadline):
        super().__init__(items)
        self.deadline, self.stopped = deadline, False

    def __iter__(self) -> Iterator[T]:
        for item in super().__iter__():
            if self.deadline.passed():
                self.stopped = True
                return
            yield item
