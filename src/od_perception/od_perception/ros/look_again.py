"""/od/perception/look_again (od_interfaces_py/LookAgain) for perception_node: another look at the
table with every camera, asked for by the clear-table loop before it stops with objects left.

The look takes the newest /camera/depth/points cloud stamped at or after the request's
``not_before`` (waiting up to ``CLOUD_WAIT_S`` for one; none: NO_CLOUD), the second camera's cloud
of the same capture (second_view_input; missing, unreadable, in another frame or stamped more than
``max_view_offset_s`` from the first: NO_SECOND_VIEW, nothing published) and fuses them whatever the
first view's doubt rule says (policy ``always`` for this cloud). The fused result is published on
/od/objects like every observation and returned; NOT_PERCEIVED when its status is not OK. A node
whose ``second_view`` is off answers SECOND_VIEW_OFF: it has no other camera to look with.
"""

from __future__ import annotations

import time

from od_interfaces_py.srv import LookAgain
from od_perception.ros.second_view_input import SECOND_CLOUD_TOPIC

LOOK_AGAIN_SERVICE = "/od/perception/look_again"
CLOUD_WAIT_S = 2.0  # s, longest wait for a first cloud stamped at or after not_before
REASONS = {LookAgain.Request.OBJECTS_LEFT: "the loop is about to stop with objects left"}


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _answer(response: LookAgain.Response, code: int, message: str) -> LookAgain.Response:
    response.error_code, response.message = code, message
    return response


def newest_cloud(node, not_before_ns: int, wait_s: float = CLOUD_WAIT_S):
    """The node's newest first cloud stamped at or after ``not_before_ns``, waiting up to ``wait_s``
    for one; None when there is none by then."""
    deadline = time.monotonic() + wait_s
    while True:
        latest = node._latest
        if latest is not None and _ns(latest[0].header.stamp) >= not_before_ns:
            return latest[0]
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.02)


def look_again(node, request: LookAgain.Request, response: LookAgain.Response) -> LookAgain.Response:
    """Serve one LookAgain request on perception_node ``node`` (module docstring)."""
    R = LookAgain.Response
    if request.reason not in REASONS:
        return _answer(response, R.INVALID_REQUEST, f"unknown reason {request.reason}; expected one of "
                       f"{sorted(REASONS)}")
    if node.params.second_view == "off":
        return _answer(response, R.SECOND_VIEW_OFF, "second_view is off: no other camera to look with")
    msg = newest_cloud(node, _ns(request.not_before))
    if msg is None:
        return _answer(response, R.NO_CLOUD, f"no cloud on /camera/depth/points stamped at or after "
                       f"{request.not_before.sec}.{request.not_before.nanosec:09d} within {CLOUD_WAIT_S:g} s")
    views, why_not = node.second.view_for(msg.header.stamp, node.perception)
    if views and abs(views[0].stamp_offset_s) > node.perception.max_view_offset_s:
        views, why_not = [], (f"the nearest cloud on {SECOND_CLOUD_TOPIC} is {views[0].stamp_offset_s:+.2f} s "
                              f"from the first (limit {node.perception.max_view_offset_s} s)")
    if not views:
        return _answer(response, R.NO_SECOND_VIEW, why_not or "no second view")
    reason = REASONS[request.reason]
    with node._busy:
        result = node._process(msg, views=views, reasons=[reason])
        published = node.last_published
    if result is None or published is None:
        return _answer(response, R.INVALID_REQUEST, "the first cloud could not be read or is in another frame")
    response.objects, response.reasons = published, [reason]
    if any(SECOND_CLOUD_TOPIC in w for w in result.warnings):  # fusion dropped it (e.g. an empty cloud)
        return _answer(response, R.NO_SECOND_VIEW, "; ".join(result.warnings))
    if published.status != published.OK:
        return _answer(response, R.NOT_PERCEIVED, published.message)
    return _answer(response, R.NONE, f"fused {SECOND_CLOUD_TOPIC} ({reason}): {node._summary(result)}")
