"""ServicePlanner's waits (issue 13): a request that went to a server already replaced is sent
again and answered; a request lost to a death is not resent; built from stand-ins for the
client, the watch and the node."""

import time
from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")

from rclpy.clock import Clock  # noqa: E402

from od_grasp_planner.ros import service_planner  # noqa: E402
from od_grasp_planner.ros.server_watch import Loss  # noqa: E402
from od_grasp_planner.ros.service_planner import MAX_SENDS, PlannerUnavailable, ServicePlanner  # noqa: E402
from od_interfaces_py.srv import PlanMotion  # noqa: E402

SERVICE = "/od/plan_motion"


class Future:
    def __init__(self, answer=None):
        self.answer = answer

    def done(self) -> bool:
        return self.answer is not None

    def result(self):
        return self.answer


class LateFuture(Future):
    """Answered ``after_s`` seconds after it was made."""

    def __init__(self, after_s: float):
        super().__init__(PlanMotion.Response(error_code=0, message="planned late"))
        self.at = time.monotonic() + after_s

    def done(self) -> bool:
        return time.monotonic() >= self.at


class Client:
    """Answers the ``answered_at``-th request (1-based; 0: none); records every send and removal."""

    def __init__(self, answered_at: int):
        self.answered_at, self.sent, self.removed = answered_at, [], []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request):
        self.sent.append(request)
        ok = len(self.sent) == self.answered_at
        return Future(PlanMotion.Response(error_code=0, message="planned") if ok else None)

    def remove_pending_request(self, future) -> None:
        self.removed.append(future)


class Watch:
    """Reports ``loss`` for every send; the supervisor's pid of the server is ``pid``."""

    def __init__(self, loss: Loss | None, pid: str | None = None):
        self.loss, self.pid = loss, pid

    def sent(self, service: str):
        return SimpleNamespace(service=service, pid=self.pid)

    def lost(self, _sent):
        return self.loss


class Node:
    def __init__(self):
        self.warnings: list[str] = []

    def create_client(self, *_args, **_kwargs):
        return None

    def get_clock(self) -> Clock:
        return Clock()

    def get_logger(self):
        return SimpleNamespace(warning=self.warnings.append)


def _planner(loss: Loss | None, answered_at: int, timeout_s: float = 1.0):
    node = Node()
    planner = ServicePlanner(node, timeout_s=timeout_s, watch=Watch(loss))
    return planner, Client(answered_at), node


def test_a_request_to_a_replaced_server_is_sent_again_and_answered():
    planner, client, node = _planner(Loss("a new server appeared", resend=True), answered_at=2)
    response = planner._call(client, SERVICE, PlanMotion.Request())
    assert response.message == "planned" and len(client.sent) == 2 and len(client.removed) == 1
    assert planner.resends == 1 and node.warnings == [f"a new server appeared: sending the {SERVICE} request again"]
    assert client.sent[0].deadline == client.sent[1].deadline  # the same request, the same deadline


def test_resends_are_bounded():
    planner, client, _ = _planner(Loss("a new server appeared", resend=True), answered_at=0)
    with pytest.raises(PlannerUnavailable, match=f"a new server appeared: the {SERVICE} request is lost"):
        planner._call(client, SERVICE, PlanMotion.Request())
    assert len(client.sent) == MAX_SENDS == len(client.removed)


def test_a_request_lost_to_a_death_is_not_sent_again():
    planner, client, _ = _planner(Loss("planner_node is down"), answered_at=2)
    with pytest.raises(PlannerUnavailable, match="planner_node is down"):
        planner._call(client, SERVICE, PlanMotion.Request())
    assert len(client.sent) == 1 and planner.resends == 0


def test_no_sign_and_no_answer_ends_at_the_deadline():
    planner, client, _ = _planner(None, answered_at=0, timeout_s=0.01)
    with pytest.raises(PlannerUnavailable, match="did not answer"):
        planner._call(client, SERVICE, PlanMotion.Request())
    assert len(client.sent) == 1


def test_a_silent_server_that_never_answered_us_gets_the_request_again(monkeypatch):
    """CI (2026-12-16): the first request to a restarted planner_node vanished with no sign on the
    graph (its request reader had not matched the executor's writer yet) and the goal waited 60 s.
    A server whose pid has not answered us yet gets the request again after a silence."""
    monkeypatch.setattr(service_planner, "FIRST_ANSWER_SILENCE_S", 0.3)
    node = Node()
    planner = ServicePlanner(node, timeout_s=5.0, watch=Watch(None, pid="200"))
    client = Client(answered_at=2)
    assert planner._call(client, SERVICE, PlanMotion.Request()).message == "planned"
    assert len(client.sent) == 2 and planner.resends == 1 and "no answer in 0.3 s" in node.warnings[0]
    # The same server answered before: its silence is planning, not a lost request.
    quiet = Client(answered_at=0)
    planner.timeout_s = 0.5
    with pytest.raises(PlannerUnavailable, match="did not answer"):
        planner._call(quiet, SERVICE, PlanMotion.Request())
    assert len(quiet.sent) == 1


def test_a_slow_first_answer_is_taken_after_the_request_was_sent_again(monkeypatch):
    """A restarted planner's first plan can outlast the silence (a loaded machine): the request is
    sent again, and the first copy's answer is the answer. It used to be dropped, the copy planned
    after it, and past 3 silences the request was called lost although the planner was planning."""
    monkeypatch.setattr(service_planner, "FIRST_ANSWER_SILENCE_S", 0.1)
    node = Node()
    planner = ServicePlanner(node, timeout_s=5.0, watch=Watch(None, pid="300"))
    client = Client(answered_at=0)
    first = LateFuture(0.5)  # answered after the second send (0.1 s) and before the third (0.3 s)
    client.call_async = lambda request: client.sent.append(request) or (first if len(client.sent) == 1 else Future())
    t0 = time.monotonic()
    assert planner._call(client, SERVICE, PlanMotion.Request()).message == "planned late"
    assert time.monotonic() - t0 < 2.0 and len(client.sent) >= 2 and planner.resends == len(client.sent) - 1
    assert first not in client.removed and len(client.removed) == len(client.sent) - 1  # unanswered copies dropped


def test_the_last_copy_waits_for_the_deadline_not_for_a_silence(monkeypatch):
    """Silence from a new server sends the request again at most MAX_SENDS times in all; the last
    copy is not called lost after a silence: it waits for its deadline like any request."""
    monkeypatch.setattr(service_planner, "FIRST_ANSWER_SILENCE_S", 0.05)
    planner = ServicePlanner(Node(), timeout_s=1.0, watch=Watch(None, pid="400"))
    client = Client(answered_at=0)
    t0 = time.monotonic()
    with pytest.raises(PlannerUnavailable, match="did not answer within 1 s"):
        planner._call(client, SERVICE, PlanMotion.Request())
    assert len(client.sent) == MAX_SENDS == len(client.removed) and time.monotonic() - t0 > 1.0
