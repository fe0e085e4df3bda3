"""A console script piped into a reader that stops early ends quietly, as Unix tools do."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from od_grasp_planner.cli_output import BROKEN_PIPE_EXIT_CODE

_SCRIPT = textwrap.dedent(
    """
    import sys
    from od_grasp_planner.cli_output import quiet_on_broken_pipe

    @quiet_on_broken_pipe
    def main() -> int:
        for i in range(200000):
            print(f"line {i} " + "x" * 60)
        return 0

    sys.exit(main())
    """
)


def _run_into_closed_pipe(script: str) -> tuple[int, str]:
    writer = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert writer.stdout is not None and writer.stderr is not None
    writer.stdout.readline()  # read one line, then stop listening, like `head -1`
    writer.stdout.close()
    stderr = writer.stderr.read().decode()
    return writer.wait(timeout=60), stderr


def test_a_closed_pipe_ends_the_command_quietly() -> None:
    code, stderr = _run_into_closed_pipe(_SCRIPT)
    assert code == BROKEN_PIPE_EXIT_CODE
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr


def test_without_the_wrapper_python_prints_a_traceback() -> None:
    # The control: the same script unwrapped is what od-bag info | head printed before.
    unwrapped = _SCRIPT.replace("@quiet_on_broken_pipe\n", "")
    code, stderr = _run_into_closed_pipe(unwrapped)
    assert code != 0
    assert "BrokenPipeError" in stderr


def test_the_console_scripts_are_wrapped() -> None:
    from od_grasp_planner import graspdb_cli, planning_cli
    from od_grasp_planner.ros import replay
    from od_grasp_sim import bag_cli, benchmark_cli, perception_eval_cli, scenes_cli

    for module in (planning_cli, graspdb_cli, replay, bag_cli, benchmark_cli, scenes_cli, perception_eval_cli):
        assert module.main.__wrapped__ is not None, module.__name__
