"""Which of a benchmark's fallen objects also fall with nobody touching the table.

``od-bench`` charges every fall to the run. A pile that topples by itself (a can balanced on a
can whose contact points wander until one carries the load) is then counted against the method.
For every run of a results directory that lost an object, this rebuilds the run's world exactly
as ``od-bench`` did (``benchmark.prepare_world``: same scene, seed and physics), leaves it alone
for ``horizon_s`` seconds of simulated time, and reports for each of the run's fallen objects the
first time it falls there by the authors' rule (``table_changes.fallen_objects``, checked every
0.25 s), or that it stands.

    python -m od_grasp_sim.untouched_falls results/bench [--methods od gr] [--seed 0] [--horizon-s 60]

The seed must be the one od-bench ran with (its random drops depend on it).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from od_grasp_planner.object_catalogue import Catalogue, load_catalogue
from od_grasp_planner.table_changes import fallen_objects
from od_grasp_sim.benchmark import SceneSpec, prepare_world

CHECK_PERIOD_S = 0.25


@dataclass(frozen=True)
class UntouchedFall:
    """One fallen object of a run, and when (s after prepare_world) it falls untouched (None: stands)."""

    scene: str
    method: str
    objects: int
    name: str
    untouched_at_s: float | None


def spec_from_record(record: dict) -> SceneSpec:
    """The SceneSpec od-bench ran for one runs.jsonl record (published file or random drop)."""
    key = str(record["scene"])
    if not record.get("generator"):
        return SceneSpec(int(record["objects"]), 0, Path(key))
    parts = key.split("-")
    unknown = next((int(p[1:]) for p in parts if p.startswith("u") and p[1:].isdigit()), 0)
    return SceneSpec(int(record["objects"]), int(parts[-1]), generator=str(record["generator"]),
                     unknown_objects=unknown)


def untouched_falls(record: dict, catalogue: Catalogue, seed: int, horizon_s: float = 60.0) -> list[UntouchedFall]:
    """The run's fallen objects, each with the time it falls in the idle world (None: it stands)."""
    fallen = list(record.get("fallen_names") or [])
    if not fallen:
        return []
    world, scene = prepare_world(spec_from_record(record), catalogue, seed)
    first: dict[str, float] = {}
    steps = max(1, int(round(CHECK_PERIOD_S / world.time_step)))
    with world:
        for k in range(int(round(horizon_s / CHECK_PERIOD_S))):
            world.step(steps)
            for name in fallen_objects(scene, world.object_poses()):
                first.setdefault(name, (k + 1) * steps * world.time_step)
            if all(n in first for n in fallen):
                break
    return [UntouchedFall(str(record["scene"]), str(record["method"]), int(record["objects"]), n, first.get(n))
            for n in fallen]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="an od-bench --out directory (its runs.jsonl)")
    parser.add_argument("--methods", nargs="+", default=["od", "gr"], help="methods to check")
    parser.add_argument("--seed", type=int, default=0, help="the seed od-bench ran with")
    parser.add_argument("--horizon-s", type=float, default=60.0, help="idle simulated time, s")
    args = parser.parse_args(argv)
    runs_file = args.results / "runs.jsonl"
    if not runs_file.is_file():
        print(f"no runs.jsonl in {args.results}", file=sys.stderr)
        return 2
    if not args.horizon_s > 0:
        print(f"--horizon-s must be positive, got {args.horizon_s}", file=sys.stderr)
        return 2
    catalogue = load_catalogue()
    totals: Counter = Counter()
    for number, line in enumerate(runs_file.read_text().splitlines(), start=1):
        try:
            record = json.loads(line)
            if record.get("method") not in args.methods:
                continue
            falls = untouched_falls(record, catalogue, args.seed, args.horizon_s)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:  # json, spec or scene file
            print(f"{runs_file}:{number}: not a run od-bench wrote ({exc})", file=sys.stderr)
            return 2
        for fall in falls:
            when = "stands" if fall.untouched_at_s is None else f"falls untouched at {fall.untouched_at_s:.2f} s"
            print(f"{fall.method} {fall.scene} {fall.name}: {when}", flush=True)
            totals[(fall.objects, fall.method, "fallen")] += 1
            totals[(fall.objects, fall.method, "untouched")] += fall.untouched_at_s is not None
    print(f"\n| N | method | fallen | also fall untouched within {args.horizon_s:g} s |\n|---|---|---|---|")
    for n, method in sorted({(k[0], k[1]) for k in totals}):
        print(f"| {n} | {method} | {totals[(n, method, 'fallen')]} | {totals[(n, method, 'untouched')]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
