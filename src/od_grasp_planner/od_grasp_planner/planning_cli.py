"""od-plan: plan one scene file (published format) without simulation.

    od-plan SCENE_FILE [--method od|gr] [--sequence] [--json] [--start-joints q1 .. q6]

Human summary by default; with --json exactly one JSON object on stdout (see the README). With
--sequence the whole-table plan (sequence_planning.plan_sequence): every pick in order with every
motion of it, and the objects left with their codes.
Exit codes: 0 when planning ran (a grasp found, or "grasp": null with the reason), 2 for bad
input (the one-line error names the file and line).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

import numpy as np

from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_planner.object_catalogue import CatalogueError, load_catalogue
from od_grasp_planner.pipeline import METHODS, PlannerContext, plan_table
from od_grasp_planner.plan_types import STAGES, TablePlan
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import Scene, SceneFormatError, load_scene_file


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="od-plan", description=__doc__.split("\n\n")[0])
    p.add_argument("scene_file", help="scene file: 'name x y z qx qy qz qw' per line (world frame, metres)")
    p.add_argument("--method", choices=METHODS, default="od", help="od (obstruction degree) or gr (grasp ranking)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument("--sequence", action="store_true", help="plan the whole table: every pick and its motions")
    p.add_argument("--start-joints", type=float, nargs=6, metavar="Q", help="start joints, rad (default: home)")
    p.add_argument("--catalogue", help="object catalogue YAML (default: the package's config/objects.yaml)")
    return p


def _summary(scene: Scene, plan: TablePlan) -> str:
    lines = [f"method {plan.method}: {len(scene.objects)} objects on the table: {', '.join(scene.names) or '-'}"]
    if plan.matrix is not None:
        names = plan.names
        width = max(8, *(len(n) for n in names))
        lines.append("obstruction matrix M[i][j] (how much column j obstructs grasping row i):")
        lines.append(" " * width + " " + " ".join(f"{n[:8]:>8}" for n in names) + "  unknown")
        for name, row in zip(names, plan.matrix, strict=True):
            lines.append(f"{name:<{width}} " + " ".join(f"{v:8.3f}" for v in row))
        proof = "optimal" if plan.order_optimal else "best found, not proven optimal"
        lines.append(f"order: {' -> '.join(plan.order)} (cost {plan.order_cost:.4f}, {proof})")
    if plan.success:
        c = plan.candidate
        p = c.world_from_grasp[:3, 3]
        lines.append(
            f"grasp: {c.object_name} #{c.grasp_id} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, "
            f"approach ({c.approach[0]:.2f}, {c.approach[1]:.2f}, {c.approach[2]:.2f}), "
            f"opening {c.opening_m * 1000:.0f} mm, after {plan.trials} motion-planning trials"
        )
        lines.append("joints at pre-grasp (rad): " + " ".join(f"{v:.3f}" for v in plan.pick.q_pregrasp))
    else:
        lines.append(f"no grasp: {plan.reason}")
    t = plan.timings_s
    lines.append(
        "timings: "
        + ", ".join(f"{k} {t[k] * 1000:.1f} ms" for k in ("candidates", "obstruction", "order", "configuration"))
    )
    return "\n".join(lines)


def _trajectory_json(trajectory) -> dict:
    return {"joint_names": list(trajectory.joint_names),
            "points": [{"t": float(t), "positions": [float(v) for v in q]}
                       for t, q in zip(trajectory.times_s, trajectory.positions, strict=True)]}


def sequence_json(plan: TablePlan, scene: Scene) -> dict:
    """`od-plan --sequence --json`: today's document plus "sequence", "unreachable" and a total time."""
    out = plan.to_json_dict(scene)
    out["sequence"] = [{"object": p.object_name, "grasp": p.grasp_json(),
                        "motions": {k: _trajectory_json(t) for k, t in p.motions.items()}, "trials": int(p.trials)}
                       for p in plan.sequence]
    out["unreachable"] = [{"object": o.object_name, "code": int(o.code), "reason": o.reason} for o in plan.left]
    out["timings_s"] = {k: float(plan.timings_s.get(k, 0.0)) for k in STAGES}
    return out


def _sequence_summary(plan: TablePlan) -> list[str]:
    lines = []
    for k, p in enumerate(plan.sequence, start=1):
        motions = ", ".join(f"{n} {t.duration_s:.2f} s" for n, t in p.motions.items())
        lines.append(f"{k}. {p.object_name} #{p.candidate.grasp_id} ({p.trials} trials, "
                     f"{p.timings_s.get('total', 0.0) * 1000:.0f} ms): {motions}")
    lines += [f"left: {o.object_name} ({o.code.name}): {o.reason}" for o in plan.left]
    return lines


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        catalogue = load_catalogue(args.catalogue)
        scene = load_scene_file(args.scene_file, catalogue)
        start = np.array(args.start_joints) if args.start_joints else HOME_JOINTS.copy()
        if not np.all(np.isfinite(start)):
            raise ValueError("--start-joints must be finite")
    except (SceneFormatError, CatalogueError, ValueError) as exc:
        print(f"od-plan: error: {exc}", file=sys.stderr)
        return 2
    context = PlannerContext.create(catalogue)
    if args.sequence:
        from od_grasp_planner.sequence_planning import plan_sequence

        plan = plan_sequence(scene, args.method, start, context)
    else:
        plan = plan_table(scene, args.method, start, context)
    if args.json:
        print(json.dumps(sequence_json(plan, scene) if args.sequence else plan.to_json_dict(scene)))
    else:
        print("\n".join([_summary(scene, plan), *(_sequence_summary(plan) if args.sequence else [])]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
