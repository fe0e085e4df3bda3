"""od-bench: the paper's simulation table, headless: OD against the grasp-ranking baseline.

    od-bench --objects 3 4 5 6 --scenes 50 --methods od gr --seed 0 --workers 2 --out DIR
    od-bench --scene-dir ../shared/scenes/zhao2021/3 --scenes 10 --methods od gr --out DIR
    od-bench --taxonomy DIR        (why each object was left, from DIR/runs.jsonl)

Per-scene records are appended to DIR/runs.jsonl as they finish, so an interrupted run resumes
where it stopped (same arguments). At the end: DIR/results.json ({"summary", "runs"}),
DIR/results.md (our table beside the published one, then the failure taxonomy of the objects
left: failure_taxonomy.py) and PNG plots.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

from od_grasp_planner.cli_output import quiet_on_broken_pipe
from od_grasp_sim.benchmark import OBSERVE_MODES, SceneSpec, run_scene
from od_grasp_sim.benchmark_report import markdown_table, summarise, taxonomy_lines, taxonomy_table, write_plots
from od_grasp_sim.scene_generation import DEFAULT_GENERATOR, GENERATORS

_CONTEXT = None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="od-bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--objects", type=int, nargs="+", default=[3, 4, 5, 6], help="objects per random scene, 1..6")
    p.add_argument("--scenes", type=int, default=50, help="scenes per N (with --scene-dir: the first K by number)")
    p.add_argument("--scene-dir", type=Path, help="run published scene files (1.txt, 2.txt, ...) from this folder")
    p.add_argument("--generator", choices=list(GENERATORS), default=DEFAULT_GENERATOR,
                   help=f"random drop procedure (default {DEFAULT_GENERATOR}; scene_generation.py)")
    p.add_argument("--unknown-objects", type=int, default=0, metavar="K",
                   help="add K test primitives outside the catalogue to each random drop (0..6, default 0)")
    p.add_argument("--methods", nargs="+", default=["od", "gr"], choices=["od", "gr"])
    p.add_argument("--seed", type=int, default=0, help="seed of the random scenes and the planners")
    p.add_argument("--workers", type=int, default=2, help="parallel worker processes")
    p.add_argument("--observe", choices=OBSERVE_MODES, default="ground_truth",
                   help="ground truth, perception (sim.yaml's camera), perception_two_views (its second_camera"
                        " fused too), or perception_on_doubt (fused when the first view leaves a doubt, and"
                        " before the loop stops with objects left)")
    p.add_argument("--out", type=Path, help="output folder (resumes if it holds runs.jsonl)")
    p.add_argument("--taxonomy", type=Path, metavar="DIR",
                   help="print why each object was left in DIR/runs.jsonl (reasons per N, then per object) and exit")
    p.add_argument("--object-padding", type=float, default=0.0, metavar="M",
                   help="collision padding around scene objects, m (default 0)")
    p.add_argument("--fall-prediction", choices=("on", "off"), default="on",
                   help="screen OD's picks in a private physics copy of the table (GR never is)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return p


def _specs(args: argparse.Namespace) -> list[SceneSpec]:
    if args.scene_dir is not None:
        def number(f: Path) -> tuple:
            return (not f.stem.isdigit(), int(f.stem) if f.stem.isdigit() else 0, f.name)

        files = sorted(args.scene_dir.glob("*.txt"), key=number)
        if not files:
            raise ValueError(f"no scene files (*.txt) in {args.scene_dir}")
        n = int(args.scene_dir.name) if args.scene_dir.name.isdigit() else 0
        return [SceneSpec(n, i + 1, f.resolve()) for i, f in enumerate(files[: args.scenes])]
    for n in args.objects:
        if not 1 <= n <= 6:
            raise ValueError(f"--objects must be within 1..6, got {n}")
    if not 0 <= args.unknown_objects <= 6:
        raise ValueError(f"--unknown-objects must be within 0..6, got {args.unknown_objects}")
    return [SceneSpec(n, i + 1, generator=args.generator, unknown_objects=args.unknown_objects)
            for n in args.objects for i in range(args.scenes)]


def _worker(job: tuple[SceneSpec, str, int, str, float, bool]) -> dict:
    global _CONTEXT
    from od_grasp_planner.pipeline import PlannerContext

    if _CONTEXT is None:
        _CONTEXT = PlannerContext.create()
    spec, method, seed, observe, padding, predict = job
    return run_scene(spec, method, _CONTEXT, seed=seed, observe_mode=observe, object_padding_m=padding,
                     fall_prediction=predict)


def _progress(done: int, total: int, run: dict, t0: float) -> None:
    elapsed = time.monotonic() - t0
    bar = "#" * int(30 * done / total)
    print(
        f"\r[{bar:<30}] {done}/{total} {elapsed:6.0f} s | {run['method']} N={run['objects']} "
        f"{Path(run['scene']).name}: picked {run['picked']}/{run['total_objects']} fallen {run['fallen']}   ",
        end="", file=sys.stderr, flush=True,
    )


def _load_runs(log_path: Path) -> list[dict]:
    lines = log_path.read_text().splitlines() if log_path.exists() else []
    return [json.loads(line) for line in lines if line.strip()]


def _recompute_left(run: dict) -> list[dict]:
    """The taxonomy of a run recorded without one, from its left_state (with this code's planner)."""
    global _CONTEXT
    import numpy as np

    from od_grasp_planner.pipeline import PlannerContext
    from od_grasp_planner.scene_files import parse_scene_text
    from od_grasp_sim.benchmark import PlanRecorder

    if _CONTEXT is None:
        _CONTEXT = PlannerContext.create()
    state = run["left_state"]
    recorder = PlanRecorder()
    recorder.scene = parse_scene_text(state["scene"], _CONTEXT.catalogue, run["scene"])
    recorder.start_q = np.asarray(state["start_joints"], dtype=float)
    recorder.excluded = {(name, int(k)) for name, k in state["excluded"]}
    recorder.success = bool(state["plan_success"])
    return recorder.diagnose(_CONTEXT, run["method"], list(run["aborted_names"]))


def _print_taxonomy(directory: Path) -> int:
    runs = _load_runs(directory / "runs.jsonl")
    if not runs:
        print(f"od-bench: error: no runs in {directory / 'runs.jsonl'}", file=sys.stderr)
        return 2
    for run in runs:
        if run["aborted"] and "left" not in run and run.get("left_state"):
            run["left"] = _recompute_left(run)
    missing = sum(1 for r in runs if r["aborted"] and "left" not in r)
    print(taxonomy_table(runs))
    print("\n".join(taxonomy_lines(runs)))
    if missing:
        print(f"({missing} runs that left objects were recorded before the taxonomy existed)")
    return 0


@quiet_on_broken_pipe
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.taxonomy is not None:
        return _print_taxonomy(args.taxonomy)
    if args.out is None:
        print("od-bench: error: --out is required (or --taxonomy DIR)", file=sys.stderr)
        return 2
    try:
        specs = _specs(args)
    except ValueError as exc:
        print(f"od-bench: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    log_path = args.out / "runs.jsonl"
    runs = _load_runs(log_path)
    done = {(r["scene"], r["method"], r["observe"]) for r in runs}
    wanted = {(s.key, m, args.observe) for s in specs for m in args.methods}
    if not 0.0 <= args.object_padding <= 0.05:
        print(f"od-bench: error: --object-padding must be within 0..0.05 m, got {args.object_padding}", file=sys.stderr)
        return 2
    predict = args.fall_prediction == "on"
    jobs = [(s, m, args.seed, args.observe, args.object_padding, predict) for s in specs for m in args.methods
            if (s.key, m, args.observe) not in done]
    print(f"od-bench: {len(wanted)} runs, {len(wanted) - len(jobs)} already in {log_path}", file=sys.stderr)
    t0 = time.monotonic()
    if jobs:
        ctx = mp.get_context("spawn")
        with ctx.Pool(max(1, args.workers)) as pool, log_path.open("a") as log:
            for i, run in enumerate(pool.imap_unordered(_worker, jobs), start=1):
                log.write(json.dumps(run) + "\n")
                log.flush()
                runs.append(run)
                _progress(i, len(jobs), run, t0)
        print(file=sys.stderr)
    runs = [r for r in runs if (r["scene"], r["method"], r["observe"]) in wanted]
    summary = summarise(runs)
    (args.out / "results.json").write_text(json.dumps({"summary": summary, "runs": runs}, indent=1))
    table = markdown_table(summary)
    (args.out / "results.md").write_text(
        f"# od-bench results\n\nCommand: `od-bench {' '.join(argv if argv is not None else sys.argv[1:])}`\n"
        f"Wall time of this invocation: {time.monotonic() - t0:.0f} s\n\n{table}\n"
        f"## Objects left, by reason (od-bench --taxonomy DIR lists them one by one)\n\n{taxonomy_table(runs)}"
    )
    if not args.no_plots:
        write_plots(summary, args.out)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
