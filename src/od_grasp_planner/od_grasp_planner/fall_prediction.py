"""Fall prediction: the interface between the planner and a physics model of the table.

Before a pick is executed, a predictor takes the observed scene and the pick's motions (joint
paths in execution order, with the gripper's opening and closing between them), plays them in a
model of the table and applies the authors' fallen-object rule (table_changes.fallen_objects) to the
model's poses before and after. The planner rejects a pick predicted to make an object fall and
tries the next candidate (pipeline.py, via PlannerContext.pick_screen).

The planner core knows only this protocol. The physics implementation lives in the simulation
package (its fall_predictor module, BulletFallPredictor) and is injected by whatever builds the
planner context: the benchmark, or planner_node through ``load_fall_predictor`` resolving a
"module:attribute" name from its parameters (set in system.yaml, which sits above the packages; a
plugin, as pluginlib resolves a class name), so the planner package imports no simulator code.
Units: metres, radians, seconds.
"""

from __future__ import annotations

import enum
import importlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.scene_files import Scene


class StageKind(enum.IntEnum):
    """The stages of one pick, in execution order (clear_table._Run.pick)."""

    PREGRASP = 0  # joint path from the current joints to the pre-grasp, gripper open
    APPROACH = 1  # straight approach to the grasp
    CLOSE = 2  # close until the fingers stall (no path)
    LIFT = 3  # straight lift by ClearTableParams.lift_m
    RAISE = 4  # straight raise of the tip to the carry height
    CARRY = 5  # joint path to the drop pose, object attached
    RELEASE = 6  # open at the drop pose: the object leaves the table (no path)


class FallOutcome(enum.IntEnum):
    """Outcome code of one prediction (code decides, the message explains)."""

    SAFE = 0  # nothing but the target is predicted to fall (objects that fall anyway aside)
    FALL_PREDICTED = 1  # one or more other objects fall by the authors' rule because of the pick
    TARGET_NOT_HELD = 2  # the model's fingers closed without holding the target (nothing else fell)
    INVALID_REQUEST = 3  # unknown target, empty or malformed motions: nothing was predicted


@dataclass(frozen=True)
class PickStage:
    """One stage of a pick: its kind, its joint path ((m, 6) radians, starting where the previous
    stage ended; None for CLOSE / RELEASE), the fraction of the joint speed limits it runs at,
    and the gripper opening in force while it runs (m between the pads; for PREGRASP the opening
    the hand is opened to before it)."""

    kind: StageKind
    path: np.ndarray | None = None
    speed_fraction: float = 0.5
    opening_m: float = 0.0


@dataclass(frozen=True)
class FallPrediction:
    """What a predictor says a pick does to the table.

    Attributes:
        outcome: FallOutcome code.
        fallen: names predicted to fall because of the pick (the target excluded), in scene order.
        disturbed_by: for every other object that moved more than the predictor's disturbance
            threshold, the stage during which it first did (the cause of a fall: a pre-grasp
            transit brushing a neighbour, the lift taking a support away, ...).
        message: for people.
        time_s: wall-clock seconds the prediction took.
        sim_time_s: simulated seconds stepped (teleported stretches not counted).
        falls_anyway: names that fall during the pick but also fall when the table is left alone
            (a pile still moving: no choice of pick keeps them standing), in scene order; they do
            not make the outcome FALL_PREDICTED.
    """

    outcome: FallOutcome
    fallen: tuple[str, ...] = ()
    disturbed_by: dict[str, StageKind] = field(default_factory=dict)
    message: str = ""
    time_s: float = 0.0
    sim_time_s: float = 0.0
    falls_anyway: tuple[str, ...] = ()

    @property
    def falls(self) -> bool:
        return self.outcome == FallOutcome.FALL_PREDICTED


@runtime_checkable
class FallPredictor(Protocol):
    """Predicts what a pick does to the other objects on the table."""

    def predict(self, scene: Scene, target_name: str, motions: Sequence[PickStage]) -> FallPrediction:
        """Play ``motions`` (PickStage, in order) that pick ``target_name`` from ``scene`` (world
        frame poses, observed or perceived) in a private model of the table; never touch the
        robot's world. Returns a FallPrediction (INVALID_REQUEST with a message for bad input)."""


@dataclass(frozen=True)
class PickRejection:
    """A feasible pick the planner did not take: object, grasp id, outcome code, objects
    predicted to fall, and the stage that first disturbed each of them."""

    object_name: str
    grasp_id: int
    outcome: FallOutcome
    fallen: tuple[str, ...]
    disturbed_by: dict[str, StageKind] = field(default_factory=dict)

    def describe(self) -> str:
        causes = ", ".join(f"{n} ({self.disturbed_by[n].name.lower()})" if n in self.disturbed_by else n
                           for n in self.fallen)
        return f"{self.object_name}/{self.grasp_id}: {self.outcome.name} {causes}"


def load_fall_predictor(spec: str, catalogue: Catalogue) -> FallPredictor:
    """Build the predictor named ``spec`` = "package.module:Attribute" (called with the catalogue).

    Raises:
        ValueError: a malformed name, a module or attribute that does not exist, or an object
            that is not a FallPredictor.
    """
    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise ValueError(f"fall predictor {spec!r} is not 'package.module:Attribute'")
    try:
        factory = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"fall predictor {spec!r} cannot be loaded: {exc}") from exc
    predictor = factory(catalogue)
    if not isinstance(predictor, FallPredictor):
        raise ValueError(f"fall predictor {spec!r} built a {type(predictor).__name__}, which has no predict()")
    return predictor


def check_motions(scene: Scene, target_name: str, motions: Sequence[PickStage]) -> str:
    """'' when the request is well formed, else what is wrong (for INVALID_REQUEST)."""
    if target_name not in scene.names:
        return f"target {target_name!r} is not in the scene ({', '.join(scene.names) or 'empty'})"
    if not motions:
        return "no motions to predict"
    for stage in motions:
        if stage.path is None:
            continue
        path = np.asarray(stage.path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 6 or not np.all(np.isfinite(path)):
            return f"{stage.kind.name} path must be (m, 6) finite joint angles, got shape {path.shape}"
        if not 0 < stage.speed_fraction <= 1:
            return f"{stage.kind.name} speed fraction must be in (0, 1], got {stage.speed_fraction}"
    return ""
