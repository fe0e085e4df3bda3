"""An observation is evidence, not truth: judge each one against the last believed one.

The clear-table loop decides "table cleared" and "fallen" from observations. One bad capture (an
all-NaN or empty cloud, a cloud without the table, a perception hiccup) shows no objects, and the
loop would believe the table empty or the objects fallen. So an observation ``now`` is
implausible, given the last believed observation ``last`` and the objects the loop handled since
its last plan (``handled``: the one being grasped, lifted or carried may leave the table), when

    now is empty and (there is no last, or last showed 2 or more objects), or
    vanished = names(last) - names(now) - handled is not empty        (objects gone without a pick),

the second rule only for observations taken with the arm clear of the view (the loop's stages
"lift", "verify" and "home" observe with the arm over the table, hiding objects it does not
hold; those observations are not kept as ``last`` either).

An observation whose source could not perceive its cloud at all (``problem``: a perception status
other than OK on ObjectPoseArray, e.g. NO_TABLE, NO_VALID_POINTS) is implausible in every stage: it
says nothing about the table. If re-observing does not help, the last believed observation is kept
(with the arm clear of the view; with the arm in view, or with none believed yet, the empty one is
returned as before): a camera that cannot see is not an empty table.

An implausible observation is re-observed (``renew()`` first asks for a capture newer than the
one just seen) up to ``max_reobservations`` times; a plausible one ends the search, and after the
bound the newest is believed (a real fall or a really empty table is then reported as before,
after a few extra captures). The verdict is a pure function (``judge_observation``);
``PlausibleObserver`` wraps an ``Observer`` callable (clear_table.Observer).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from od_grasp_planner.scene_files import Scene

LOG = logging.getLogger(__name__)
SEVERAL_OBJECTS = 2  # an empty observation after one showing this many is implausible
ARM_IN_VIEW_STAGES = ("lift", "verify", "home")  # clear_table stages that observe with the arm over the table


@dataclass(frozen=True)
class Verdict:
    """``plausible``, and in words why not (objects that vanished, or an empty table)."""

    plausible: bool
    reason: str = ""


def judge_observation(now: Scene, last: Scene | None, handled: set[str] = frozenset(),
                      arm_in_view: bool = False, problem: str = "") -> Verdict:
    """Whether ``now`` can be believed after ``last`` (module docstring); ``handled``: names the
    loop grasped or carried since it last planned; ``arm_in_view``: only the empty rule applies;
    ``problem``: why the source could not perceive ``now`` ("" = it did)."""
    if problem:
        return Verdict(False, f"the cloud could not be perceived ({problem})")
    if not now.objects and (last is None or len(last.objects) >= SEVERAL_OBJECTS):
        shown = "no earlier observation" if last is None else f"the last one showed {len(last.objects)}"
        return Verdict(False, f"no objects observed ({shown})")
    if last is not None and not arm_in_view:
        vanished = [n for n in last.names if n not in set(now.names) and n not in handled]
        if vanished:
            return Verdict(False, f"{', '.join(vanished)} vanished without being picked")
    return Verdict(True)


@dataclass
class PlausibleObserver:
    """An Observer that re-observes implausible observations (at most ``max_reobservations`` times).

    Attributes:
        observe: the wrapped Observer.
        renew: called before each re-observation, so that it waits for a newer capture (for a
            streamed source such as perception); None when the source has nothing newer to wait for.
        max_reobservations: re-observations of one implausible observation before it is believed.
        reobservations: re-observations made so far (all calls).
        problem: called after each observation: why its source could not perceive it ("" when it
            did; e.g. RosRobotBackend.observation_problem); None: every observation was perceived.
    """

    observe: Callable[[], Scene]
    renew: Callable[[], None] | None = None
    problem: Callable[[], str] | None = None
    max_reobservations: int = 3
    reobservations: int = 0
    last: Scene | None = None
    handled: set[str] = field(default_factory=set)
    stage: str = ""

    def note_stage(self, stage: str, name: str) -> None:
        """Feedback hook: a new plan clears ``handled``; any stage naming an object adds it."""
        self.stage = stage
        if stage == "plan":
            self.handled.clear()
        elif name:
            self.handled.add(name)

    def __call__(self) -> Scene:
        scene = self.observe()
        arm_in_view = self.stage in ARM_IN_VIEW_STAGES
        problem = self._problem()
        for attempt in range(self.max_reobservations):
            verdict = judge_observation(scene, self.last, self.handled, arm_in_view, problem)
            if verdict.plausible:
                break
            LOG.warning("implausible observation (%s): re-observing (%d of %d)", verdict.reason, attempt + 1,
                        self.max_reobservations)
            self.reobservations += 1
            if self.renew is not None:
                self.renew()
            scene = self.observe()
            problem = self._problem()
        if problem and not arm_in_view and self.last is not None:
            LOG.warning("still not perceived after %d re-observations (%s): keeping the last observation",
                        self.max_reobservations, problem)
            return self.last
        if not arm_in_view or self.last is None:
            self.last = scene
        return scene

    def _problem(self) -> str:
        return self.problem() if self.problem is not None else ""
