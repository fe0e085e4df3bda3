"""Objects outside the catalogue in a benchmark run: were they identified as such, picked, fallen?

[ours] issue 18. The simulator's test primitives (scene_generation.UNKNOWN_TEST_OBJECTS) carry
primitive names (object_catalogue), and so do the objects perception fits to clusters no
catalogue model explains; their names differ (the fitted size is measured, its tag is
perception's), so everything here is judged on the simulator's ground truth:

- identified: at the run's first observation, an observed object with a primitive name has its
  centre within IDENTIFIED_WITHIN_M (3 cm) of the test object's centre (ground-truth observation:
  always, the names are the simulator's); ``as_catalogue``: the nearest observed object within that
  distance has a catalogue name instead; ``missed``: none within it.
- picked: gone from the world at the end and not judged fallen (the simulator removes delivered
  objects at the drop pose); fallen: in the run's fallen list (ground truth in both modes);
  left: still on the table at the end.

The loop's fallen rule compares ground-truth observations (the benchmark's judge) and excludes the
object it grasped; perception names a fitted object otherwise than the simulator, so
``GroundTruthJudge.name_of`` gives the ground-truth name of a grasped object: the one whose centre
lay nearest (within IDENTIFIED_WITHIN_M) to where perception last saw it, in the ground truth
taken before the pick (on tables with test primitives only).

``python -m od_grasp_sim.unknown_objects DIR`` sums these over DIR/runs.jsonl per N and method.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from od_grasp_planner.object_catalogue import is_primitive_name
from od_grasp_planner.scene_files import Scene

IDENTIFIED_WITHIN_M = 0.03
COUNTS = ("total", "identified", "as_catalogue", "missed", "picked", "fallen", "left")


class UnknownTally:
    """An observer (() -> Scene) that keeps its first observation, to judge identification."""

    def __init__(self, observe: Callable[[], Scene], truth: Scene):
        self._observe = observe
        self.truth = truth
        self.first: Scene | None = None
        self.last_seen: dict[str, np.ndarray] = {}  # object name -> its last observed position

    def __call__(self) -> Scene:
        scene = self._observe()
        if self.first is None:
            self.first = scene
        self.last_seen.update((o.name, o.pose[:3].copy()) for o in scene.objects)
        return scene

    def record(self, final_truth: Scene, fallen: list[str]) -> dict[str, int]:
        """Counts (COUNTS) for the test primitives of ``truth``, judged as the module docstring says."""
        unknown = [o for o in self.truth.objects if is_primitive_name(o.name)]
        counts = dict.fromkeys(COUNTS, 0)
        counts["total"] = len(unknown)
        seen = self.first.objects if self.first is not None else []
        positions = np.array([o.pose[:3] for o in seen]).reshape(-1, 3)
        remaining = set(final_truth.names)
        for obj in unknown:
            distance = np.linalg.norm(positions - obj.pose[:3], axis=1) if len(seen) else np.zeros(0)
            near = np.flatnonzero(distance <= IDENTIFIED_WITHIN_M)
            if any(is_primitive_name(seen[k].name) for k in near):
                counts["identified"] += 1
            elif len(near):
                counts["as_catalogue"] += 1
            else:
                counts["missed"] += 1
            if obj.name in fallen:
                counts["fallen"] += 1
            elif obj.name in remaining:
                counts["left"] += 1
            else:
                counts["picked"] += 1
        return counts


class GroundTruthJudge:
    """The judge of the fallen rule: ground truth (() -> Scene), with name_of (module docstring)."""

    def __init__(self, truth: Callable[[], Scene], tally: UnknownTally):
        self._truth = truth
        self._tally = tally
        self.previous: Scene | None = None
        self.current: Scene | None = None

    def __call__(self) -> Scene:
        self.previous, self.current = self.current, self._truth()
        return self.current

    def name_of(self, name: str) -> str:
        """The ground-truth name of the object the loop calls ``name``: on tables with test
        primitives, the truth object nearest (within IDENTIFIED_WITHIN_M) to where the loop last
        saw ``name``, unless ``name`` itself lies there (perception may take a primitive for a
        catalogue object too); elsewhere ``name`` (the figures of catalogue-only tables stay as
        they were)."""
        before = self.previous if self.previous is not None else self.current
        seen = self._tally.last_seen.get(name)
        if before is None or seen is None or not any(is_primitive_name(n) for n in self._tally.truth.names):
            return name
        positions = np.array([o.pose[:3] for o in before.objects]).reshape(-1, 3)
        if len(positions) == 0:
            return name
        distance = np.linalg.norm(positions - seen, axis=1)
        if name in before.names and distance[before.names.index(name)] <= IDENTIFIED_WITHIN_M:
            return name
        k = int(np.argmin(distance))
        return before.objects[k].name if distance[k] <= IDENTIFIED_WITHIN_M else name


def summarise_unknown(runs: list[dict]) -> list[dict]:
    """Per (objects, unknown objects, method, observe): scenes, tables cleared and the COUNTS summed."""
    groups: dict[tuple, list[dict]] = {}
    for run in runs:
        k = sum(1 for line in run.get("initial_scene", "").splitlines() if is_primitive_name(line.split(" ")[0]))
        groups.setdefault((run["objects"], k, run["method"], run["observe"]), []).append(run)
    rows = []
    for (n, k, method, observe), group in sorted(groups.items()):
        row = {"objects": n, "unknown_objects": k, "method": method, "observe": observe, "scenes": len(group),
               "cleared": sum(bool(r["cleared"]) for r in group),
               "picked_all": sum(r["picked"] for r in group), "total_all": sum(r["total_objects"] for r in group),
               "fallen_all": sum(r["fallen"] for r in group)}
        for c in COUNTS:
            row[c] = sum(r.get("unknown", {}).get(c, 0) for r in group)
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("| N | unknown per table | method | observe | scenes | unknown objects | identified | as catalogue | "
            "missed | picked | fallen | left | all picked | all fallen | cleared |\n" + "|---" * 15 + "|\n")
    return head + "".join(
        f"| {r['objects']} | {r['unknown_objects']} | {r['method']} | {r['observe']} | {r['scenes']} | {r['total']} | "
        f"{r['identified']} | {r['as_catalogue']} | {r['missed']} | {r['picked']} | {r['fallen']} | {r['left']} | "
        f"{r['picked_all']}/{r['total_all']} | {r['fallen_all']} | {r['cleared']} |\n" for r in rows)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        sys.stderr.write("usage: python -m od_grasp_sim.unknown_objects DIR  (an od-bench output folder)\n")
        return 2
    path = Path(args[0]) / "runs.jsonl"
    try:
        runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, ValueError) as exc:
        sys.stderr.write(f"{path}: {exc}\n")
        return 2
    sys.stdout.write(markdown(summarise_unknown(runs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
