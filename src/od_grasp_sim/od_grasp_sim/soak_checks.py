"""Does a clear-table goal's result match the simulator's ground truth? (the soak's verdict)

For one goal: ``initial`` = objects on the table after the reset, the result's ``picked`` /
``fallen`` / ``aborted`` / ``success``, and ``on_table`` = ground truth after the goal ended
(None when the simulator was restarted during the goal: its world is gone, so only the result's
own consistency can be checked, and success is itself a problem: the loop cannot have cleared a
table that no longer exists). Problems, each a sentence:

- a picked or fallen object that was not on the table, or one picked twice (an object may be
  both fallen and picked: the authors' rule counts one that moved more than 10 cm as fallen, and
  the loop then picks it where it lies);
- a picked object still on the table (ground truth);
- success while ground truth still shows objects;
- (``complete`` outcomes only: succeeded or aborted on their own, not cancelled or cut off) an
  object neither on the table, nor picked, nor fallen: it left the table without being reported.
"""

from __future__ import annotations

from collections.abc import Sequence


def goal_problems(initial: Sequence[str], picked: Sequence[str], fallen: Sequence[str], success: bool,
                  on_table: Sequence[str] | None, complete: bool) -> list[str]:
    """The ways the result disagrees with ground truth (empty list: it matches)."""
    problems = []
    start = set(initial)
    if len(set(picked)) != len(picked):
        problems.append(f"an object was picked twice: {list(picked)}")
    if unknown := sorted((set(picked) | set(fallen)) - start):
        problems.append(f"reported objects that were not on the table: {unknown}")
    if on_table is None:
        if success:
            problems.append("reported cleared although the simulator was restarted during the goal (its table is gone)")
        return problems
    if still := sorted(set(picked) & set(on_table)):
        problems.append(f"reported picked but still on the table: {still}")
    if success and on_table:
        problems.append(f"reported cleared but ground truth shows {sorted(on_table)}")
    if complete and (lost := sorted(start - set(on_table) - set(picked) - set(fallen))):
        problems.append(f"left the table without being reported picked or fallen: {lost}")
    return problems
