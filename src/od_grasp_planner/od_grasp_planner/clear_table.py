"""The clear-table loop, shared by the headless benchmark and the executor node: a sequencer of
stages that plans nothing itself.

One cycle: observe the table -> ask the planner for the next grasp (a TablePlan whose PickPlan holds
the timed path to the pre-grasp and the straight approach) -> stages open, move, approach, close,
lift, verify, carry, release, each returning a StageOutcome (an outcomes.ErrorCode and a message);
the next cycle starts from the drop pose. After a failed grasp the hand opens and the arm returns
home first (stage home: when the hand is stuck at the object, lifting straight up, else backing out
along the approach axis, then planning home again). After each cycle the authors' fallen-object
rule (table_changes.fallen_objects) compares the observation before the cycle with the one after
it. The loop ends when the table is empty (NONE), when no feasible grasp remains (the planner's
code; the objects left are "aborted"), on cancel (CANCELLED), on a robot fault
(CANNOT_RETURN_HOME) or at the cycle bound (CYCLE_LIMIT).

Every motion comes from a Planner (planner_interface.py): the pick's first motions with the plan,
the lift, raise, carry, home and recovery motions from plan_motion on the scene this loop last saw
(with what the arm hides kept, with_hidden). The loop only chooses the scene, the held object and
the distances; it executes each planned trajectory as timed, bridged from the measured joints.

Replanning (ClearTableParams.replan): "always" (the paper's loop, the benchmark's default) plans
the next grasp on every observation. "on_change" asks once for the whole-table plan
(Planner.plan_sequence) and executes its picks one after the other, with their planned lift and
carry, while each re-observation matches the prediction (the table before minus the picked
object, every object within change_tolerance_m of its predicted position, none new, none gone);
a failed grasp or a departing observation discards the rest of the sequence and replans.

Looking again (issue 18, ``look_again``): when no feasible grasp remains while objects are left, the
loop asks once for another look at the table (perception fused with a second camera) and, when that
look shows a table other than the one it planned on, plans on it before giving up.

The robot is reached only through RobotBackend (robot_interface.py), so the same loop drives the
in-process pybullet backend and the ROS action clients of the executor node.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from od_grasp_planner.outcomes import ErrorCode
from od_grasp_planner.plan_types import STAGES, PickPlan, TablePlan
from od_grasp_planner.planner_interface import MotionKind, MotionRequest, Planner
from od_grasp_planner.robot_description import APPROACH_DISTANCE_M, MAX_OPENING_M
from od_grasp_planner.robot_interface import GripperResult, RobotBackend
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.table_changes import fallen_objects, matches_prediction, with_hidden
from od_grasp_planner.trajectory import Trajectory

REPLAN_MODES = ("always", "on_change")


@dataclass(frozen=True)
class StageOutcome:
    """Outcome of one stage: ``code`` NONE when it succeeded, else why not (``message``)."""

    code: ErrorCode
    message: str = ""

    @property
    def success(self) -> bool:
        return self.code == ErrorCode.NONE


OK = StageOutcome(ErrorCode.NONE)


def judge_grasp(stalled: bool, z_before_m: float, z_after_m: float | None, lift_m: float,
                min_rise_fraction: float) -> StageOutcome:
    """The grasp verdict after the lift: the fingers stalled on something and the object rose by at
    least ``min_rise_fraction`` of the hand's ``lift_m`` (object z before and after, metres; None
    after: not seen any more, as perception may miss an object lifted off the table: taken as risen)."""
    if not stalled:
        return StageOutcome(ErrorCode.GRASP_EMPTY, "the fingers closed on nothing")
    if z_after_m is not None and z_after_m - z_before_m < min_rise_fraction * lift_m:
        return StageOutcome(ErrorCode.GRASP_SLIPPED, "the object did not rise with the hand")
    return OK


Observer = Callable[[], Scene]
# feedback(stage, object, picked so far, cycle, message, code of the stage's outcome)
Feedback = Callable[[str, str, int, int, str, ErrorCode], None]


@dataclass(frozen=True)
class ClearTableParams:
    """Loop settings. Units: metres, seconds.

    Attributes:
        lift_m: straight lift after closing.
        min_rise_fraction: the object counts as in hand when it rose by this fraction of lift_m.
        opening_margin_m: extra opening beyond the planned one before the approach.
        carry_height_m: before carrying, the tip rises straight up to this world height (as far as
            reachable); the tallest object (0.206 m) stands on the table top at 0.02 m.
        max_cycles: safety bound on observe-plan-execute cycles (0 = 3 x objects + 3).
        replan: "always" or "on_change" (see the module docstring).
        change_tolerance_m: with on_change, how far an object may be from its predicted position.
    """

    lift_m: float = 0.10
    min_rise_fraction: float = 0.5
    opening_margin_m: float = 0.01
    carry_height_m: float = 0.40
    max_cycles: int = 0
    replan: str = "always"
    change_tolerance_m: float = 0.01


@dataclass
class ClearTableResult:
    success: bool = False
    code: ErrorCode = ErrorCode.NONE
    message: str = ""
    picked: list[str] = field(default_factory=list)
    fallen: list[str] = field(default_factory=list)
    aborted: list[str] = field(default_factory=list)
    failed_grasps: int = 0
    trials: int = 0
    unreachable: int = 0
    cycles: int = 0
    planning_calls: int = 0  # plan_table / plan_sequence calls (motion requests not counted)
    planning_timings_s: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    execution_time_s: float = 0.0
    wall_time_s: float = 0.0
    plans: list[TablePlan] = field(default_factory=list, repr=False)


class _Run:
    """State of one clear-table run: the stages, each returning a StageOutcome."""

    def __init__(self, observe, backend: RobotBackend, planner: Planner, method: str, params: ClearTableParams,
                 feedback, should_cancel, judge=None, look_again=None):
        self.observe, self.backend, self.planner, self.method = observe, backend, planner, method
        self.look_again = look_again
        self.params, self.feedback, self.should_cancel, self.judge = params, feedback, should_cancel, judge
        self.result = ClearTableResult()
        self.cycle = 0
        self.excluded: set[tuple[str, int]] = set()
        self.pending: list[PickPlan] = []  # on_change: the rest of the planned sequence
        self.predicted: Scene | None = None  # on_change: the table the next pending pick was planned on

    def say(self, stage: str, name: str = "", message: str = "", code: ErrorCode = ErrorCode.NONE) -> None:
        if self.feedback is not None:
            self.feedback(stage, name, len(self.result.picked), self.cycle, message, code)

    # --- motions: planned by the planner, executed as timed ----------------------------------
    def execute(self, trajectory: Trajectory | None, what: str) -> StageOutcome:
        if trajectory is None:
            return OK
        step = self.backend.execute_trajectory(trajectory.from_measured(self.backend.joint_positions()))
        self.result.execution_time_s += step.duration_s
        return OK if step.success else StageOutcome(ErrorCode.MOTION_FAILED, f"{what}: {step.reason}")

    def motion(self, kind: MotionKind, scene: Scene, what: str, **request) -> StageOutcome:
        planned = self.planner.plan_motion(MotionRequest(kind, self.backend.joint_positions(), scene, **request))
        if not planned.success:
            return StageOutcome(planned.code, f"{what}: {planned.reason}")
        return self.execute(planned.trajectory, what)

    def lift(self, name: str, scene: Scene, planned: Trajectory | None = None) -> StageOutcome:
        """The tip straight up by lift_m, the object in hand (``name``) ignored (pick_motions: LIFT);
        ``planned``: a lift planned with the sequence, executed as planned."""
        if planned is not None:
            return self.execute(planned, "lift")
        return self.motion(MotionKind.LIFT, scene, "lift", held_object=name, distance_m=self.params.lift_m)

    # --- the stages of a pick ------------------------------------------------------------------
    def open_for(self, plan: TablePlan) -> StageOutcome:
        grip = self.backend.open_gripper(min(MAX_OPENING_M, plan.candidate.opening_m + self.params.opening_margin_m))
        return OK if grip.success else StageOutcome(ErrorCode.GRIPPER_FAILED, f"gripper open failed: {grip.reason}")

    def verify(self, name: str, scene: Scene, closed: GripperResult) -> tuple[StageOutcome, Scene]:
        after = self.observe()
        now = {o.name: o.pose for o in after.objects}
        z_after = now[name][2] if name in now else None
        verdict = judge_grasp(closed.stalled, scene.get(name).pose[2], z_after, self.params.lift_m,
                              self.params.min_rise_fraction)
        return verdict, after

    def carry(self, name: str, scene: Scene, after: Scene, q_closed: np.ndarray, width_m: float) -> StageOutcome:
        """Raise the held object straight up, then carry it to the drop pose, attached in the plan.

        Seen in the hand, the object is attached where it is now; not seen (a perceived scene may
        miss an object lifted off the table), where it was grasped, relative to the hand as it
        closed. Objects the raised arm hides from the camera are kept where they were
        (with_hidden). The fingers are modelled at their measured closed width."""
        q_now = self.backend.joint_positions()
        if name in after.names:
            carry_scene, attach_q = with_hidden(after, scene, name), q_now
        else:
            carry_scene = with_hidden(Scene([*after.objects, scene.get(name)], list(after.unknown)), scene)
            attach_q = q_closed
        held = {"held_object": name, "attach_q": attach_q, "opening_m": width_m}
        step = self.motion(MotionKind.RAISE, carry_scene, "carry", distance_m=self.params.carry_height_m, **held)
        if step.success:
            step = self.motion(MotionKind.CARRY, carry_scene, "carry", **held)
        return step

    def pick(self, scene: Scene, plan: TablePlan) -> StageOutcome:
        """Execute the planned grasp up to the release: OK when the object was delivered to the
        drop pose. A failed stage is not fatal here: the caller goes home and re-observes."""
        name = plan.candidate.object_name
        self.say("pregrasp", name, plan.reason)
        step = self.open_for(plan)
        if not step.success:
            return step
        for stage in ("pregrasp", "approach"):
            self.say(stage, name)
            step = self.execute(plan.pick.motions.get(stage), stage)
            if not step.success:
                return step
        self.say("close", name)
        closed = self.backend.close_gripper()
        q_closed = self.backend.joint_positions()
        self.say("lift", name, f"gripper width {closed.width_m * 1000:.0f} mm, stalled {closed.stalled}")
        step = self.lift(name, scene, plan.pick.motions.get("lift"))
        if not step.success:
            return step
        self.say("verify", name)
        step, after = self.verify(name, scene, closed)
        if not step.success:
            return step
        self.say("carry", name)
        planned = plan.pick.motions.get("carry")
        step = self.execute(planned, "carry") if planned is not None else self.carry(name, scene, after, q_closed,
                                                                                      closed.width_m)
        if not step.success:
            return step
        self.say("release", name)
        self.backend.open_gripper(MAX_OPENING_M)
        # Picked means delivered: an object that slipped out while carrying is back on the table.
        if name in self.observe().names:
            return StageOutcome(ErrorCode.DROPPED_IN_CARRY, "the object slipped out of the hand while carrying")
        return OK

    def go_home(self, name: str, planned: Scene | None = None) -> StageOutcome:
        """Open the hand and return home from wherever the arm is (CANNOT_RETURN_HOME when no way is
        found). Objects of the ``planned`` scene that the arm now hides from the camera are kept."""
        self.say("home", name)
        self.backend.open_gripper(MAX_OPENING_M)
        seen = self.observe()
        scene = with_hidden(seen, planned) if planned is not None else seen
        step = self.motion(MotionKind.HOME, scene, "home")
        if step.success:
            return OK
        # Stuck against something (fingers at the table or an object after a failed grasp): lift
        # clear first, then plan home again; failing that, back out along the approach axis (the
        # way the hand came in) and plan again.
        if self.lift(name, scene).success and self.motion(MotionKind.HOME, scene, "home").success:
            return OK
        back_out = self.motion(MotionKind.BACK_OUT, scene, "back out", distance_m=2.0 * APPROACH_DISTANCE_M)
        if back_out.success and self.motion(MotionKind.HOME, scene, "home").success:
            return OK
        return StageOutcome(ErrorCode.CANNOT_RETURN_HOME, f"robot fault: cannot return home: {step.message}")

    # --- the loop ------------------------------------------------------------------------------
    def cancel_requested(self) -> bool:
        return self.should_cancel is not None and bool(self.should_cancel())

    def end(self, code: ErrorCode, message: str, aborted: list[str] | None = None) -> None:
        r = self.result
        r.success, r.code, r.message = code == ErrorCode.NONE, code, message
        if aborted is not None:
            r.aborted = aborted

    def plan(self, scene: Scene) -> TablePlan:
        r = self.result
        on_change = self.params.replan == "on_change"
        if on_change and self.pending and self.predicted is not None and matches_prediction(
                scene, self.predicted, self.params.change_tolerance_m):
            pick = self.pending.pop(0)
            self.say("plan", pick.object_name, f"next planned pick: {pick.object_name} (the table is as predicted)")
            return TablePlan(self.method, True, f"planned step: grasp {pick.object_name}", scene.names, pick=pick)
        self.say("plan", "", f"{len(scene.objects)} objects: {', '.join(scene.names)}")
        ask = self.planner.plan_sequence if on_change else self.planner.plan_table
        plan = ask(scene, self.method, self.backend.joint_positions(), excluded_grasps=self.excluded)
        self.pending = list(plan.sequence[1:]) if on_change else []
        r.planning_calls += 1
        r.plans.append(plan)
        r.trials += plan.trials
        r.unreachable += plan.unreachable
        for k, v in plan.timings_s.items():
            r.planning_timings_s[k] = r.planning_timings_s.get(k, 0.0) + v
        return plan

    def look_and_replan(self, scene: Scene, plan: TablePlan) -> tuple[Scene, TablePlan]:
        """Nothing feasible with objects left: look again and plan on that look when it differs from
        ``scene`` (other names, or an object moved by more than change_tolerance_m); else as given."""
        self.say("observe", "", f"nothing feasible with {len(scene.objects)} objects left: looking again")
        again = self.look_again()
        if again is None or (matches_prediction(again, scene, self.params.change_tolerance_m)
                             and len(again.unknown) == len(scene.unknown)):
            return scene, plan
        return again, self.plan(again)

    def run(self) -> ClearTableResult:
        r = self.result
        t_start = time.perf_counter()
        scene = self.observe()
        judged = self.judge() if self.judge is not None else scene
        max_cycles = self.params.max_cycles or 3 * len(scene.objects) + 3
        while True:
            if self.cancel_requested():
                self.end(ErrorCode.CANCELLED, "cancelled")
                break
            if not scene.objects:
                self.end(ErrorCode.NONE, f"table cleared: {len(r.picked)} picked, {len(r.fallen)} fallen")
                break
            if self.cycle >= max_cycles:
                self.end(ErrorCode.CYCLE_LIMIT, f"stopped after {max_cycles} cycles", scene.names)
                break
            self.cycle += 1
            plan = self.plan(scene)
            if not plan.success and self.look_again is not None:
                scene, plan = self.look_and_replan(scene, plan)
            if not plan.success:
                self.end(plan.code, f"nothing reachable: {plan.reason}", scene.names)
                break
            name = plan.candidate.object_name
            outcome = self.pick(scene, plan)
            delivered = outcome.success
            # A cancel stops the robot where it is: the pick is not a failed grasp, and no command
            # follows (each would be sent and given up on at once while the stopped one ends).
            cancelled = not delivered and self.cancel_requested()
            self.predicted = scene.without(name) if delivered else None
            if delivered:
                r.picked.append(name)
            elif not cancelled:
                r.failed_grasps += 1
                self.excluded.add((name, plan.candidate.grasp_id))
                self.say("verify", name, f"grasp failed: {outcome.message}", outcome.code)
            # After a delivery the next path starts at the drop pose (clear of the table and the
            # camera); after a failure the hand may be at the table, so it returns home first.
            home = OK if delivered or cancelled else self.go_home(name, scene)
            after = self.observe()
            judged_after = self.judge() if self.judge is not None else after
            # The judge's name of the grasped object (a judge that names objects otherwise, as the
            # benchmark's ground truth does objects perception fitted, has name_of; issue 18).
            judged_name = getattr(self.judge, "name_of", lambda n: n)(name)
            new_fallen = fallen_objects(judged, judged_after, exclude=judged_name)
            if not delivered and judged_name not in judged_after.names:
                new_fallen.append(judged_name)  # not delivered, yet gone from the table: it fell off
            r.fallen += [n for n in new_fallen if n not in r.fallen]
            judged = judged_after
            if not home.success and not self.cancel_requested():
                self.end(home.code, home.message, after.names)
                break
            # Fallen objects leave the run: the rule counts them once, and the loop keeps clearing.
            scene = after
        if r.success and r.picked:
            self.go_home("")
        r.cycles = self.cycle
        r.wall_time_s = time.perf_counter() - t_start
        return r


def clear_table(
    observe: Observer,
    backend: RobotBackend,
    planner: Planner,
    method: str,
    params: ClearTableParams | None = None,
    feedback: Feedback | None = None,
    should_cancel: Callable[[], bool] | None = None,
    judge: Observer | None = None,
    look_again: Callable[[], Scene | None] | None = None,
) -> ClearTableResult:
    """Clear the table (see the module docstring).

    Args:
        observe: () -> Scene, the objects on the table now.
        backend: the robot (RobotBackend).
        planner: every plan and motion (Planner: in_process_planner.InProcessPlanner headless, the
            executor node's ServicePlanner through planner_node).
        method: "od" or "gr".
        feedback: ``feedback(stage, object, picked, cycle, message, code)`` at every stage.
        should_cancel: polled between cycles.
        judge: (default: ``observe``) the observations the fallen-object rule compares; the
            benchmark passes the simulator's ground truth when the loop itself runs on perceived
            poses, so that an object perception misses for a moment is not counted as fallen.
        look_again: () -> Scene or None (no other look to be had), called when no feasible grasp
            remains while objects are left (module docstring); None: the loop stops there.
    Returns:
        ClearTableResult with its ErrorCode (NONE when the table was cleared).
    Raises:
        ValueError: an unknown method (before anything moves).
        Exception: whatever the backend, observer or planner raised, with ``partial_result``
            (ClearTableResult) set to what the run had done until then.
    """
    if method not in ("od", "gr"):
        raise ValueError(f"unknown method {method!r}; expected 'od' or 'gr'")
    if params is not None and params.replan not in REPLAN_MODES:
        raise ValueError(f"unknown replan mode {params.replan!r}; expected one of {', '.join(REPLAN_MODES)}")
    run = _Run(observe, backend, planner, method, params or ClearTableParams(), feedback, should_cancel, judge,
               look_again)
    try:
        return run.run()
    except Exception as exc:  # what was done so far reaches the caller in every ending
        exc.partial_result = run.result
        raise
