"""planner_node's request helpers: excluded-grasp ids, refusals with a code, late requests."""

from __future__ import annotations

from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.planning_deadline import Deadline


def parse_grasp(text: str) -> tuple[str, int]:
    name, _, gid = text.rpartition("/")
    if not name or not (gid.isascii() and gid.isdecimal()):  # "leshi/²" passed isdigit, then int() failed
        raise InvalidInput(ErrorCode.INVALID_REQUEST, f"excluded grasp {text!r} is not 'object_name/grasp_id'")
    return name, int(gid)


def refuse(response, code: ErrorCode, message: str):
    response.success, response.error_code, response.message = False, int(code), message
    return response


def late_message(deadline: Deadline) -> str:
    return f"deadline passed {-deadline.remaining_s():.2f} s before the request was served: not planned"
