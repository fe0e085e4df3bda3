"""ServerWatch (issue 13): a request whose server died is known lost from od-bringup's
/diagnostics at once, or from the graph once the dead server's reply writer left or a new one
appeared; built from bare messages and a stand-in for the node's graph queries."""

from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from od_grasp_planner.ros.graph_diagnostics import diagnostics_msg  # noqa: E402
from od_grasp_planner.ros.process_supervision import RESTARTING, NodeHealth  # noqa: E402
from od_grasp_planner.ros.server_watch import Loss, ServerWatch, wait_until_up  # noqa: E402

SERVICE = "/od/plan_motion"


class GraphStandIn:
    """The two node calls ServerWatch makes: a subscription (kept) and the reply writers' ids."""

    def __init__(self):
        self.writers: list[bytes] = [b"old"]
        self.callback = None
        self.topics: list[str] = []

    def create_subscription(self, _type, _topic, callback, _depth, callback_group=None):
        self.callback = callback

    def get_publishers_info_by_topic(self, topic, no_mangle=False):
        assert no_mangle
        self.topics.append(topic)
        return [SimpleNamespace(endpoint_gid=list(w)) for w in self.writers]


def _say(node, **health) -> None:
    node.callback(diagnostics_msg([NodeHealth("planner_node", **health), NodeHealth("sim_node", pid=1)], 5))


def test_the_supervisor_reports_a_death_and_a_restart():
    node = GraphStandIn()
    watch = ServerWatch(node, "planner_node")
    _say(node, pid=100)
    sent = watch.sent(SERVICE)
    assert watch.lost(sent) is None and watch.down() == "" and node.topics[-1] == "rr/od/plan_motionReply"
    _say(node, state=RESTARTING, restarts=0, last_exit_code=-9)
    assert watch.lost(sent) == Loss("planner_node is down (od-bringup: died (exit code -9); restart 1 of 5 pending)")
    assert wait_until_up(watch, 0.0) == watch.down() != ""
    _say(node, pid=200, restarts=1)  # restarted before the caller looked
    assert watch.lost(sent) == Loss("planner_node was restarted (pid 100 -> 200) after the request was sent")
    assert watch.lost(watch.sent(SERVICE)) is None and wait_until_up(watch, 0.0) == ""


def test_a_request_sent_after_a_restart_to_a_server_not_yet_discovered_is_sent_again():
    """The dead server's reply writer lingers after a restart; the first request after it may go
    to nobody. The new writer appearing while the pid is the send's says: send it again."""
    node = GraphStandIn()
    watch = ServerWatch(node, "planner_node")
    _say(node, pid=200, restarts=1)
    sent = watch.sent(SERVICE)  # only the dead server's writer is known yet
    node.writers = [b"old", b"new"]
    assert watch.lost(sent) == Loss(f"a new server of {SERVICE} appeared (planner_node restarted?)", resend=True)
    _say(node, pid=300, restarts=2)  # but a death after the send is a loss, not a resend
    assert watch.lost(sent).resend is False


def test_without_a_supervisor_the_graph_tells():
    node = GraphStandIn()
    watch = ServerWatch(node, "planner_node")
    node.callback(DiagnosticArray())  # diagnostics of other nodes only
    sent = watch.sent(SERVICE)
    assert watch.lost(sent) is None
    node.writers = [b"old", b"new"]
    assert watch.lost(sent) == Loss(f"a new server of {SERVICE} appeared (planner_node restarted?)", resend=True)
    node.writers = []
    assert watch.lost(sent) == Loss(f"the server of {SERVICE} left the graph (planner_node died?)")


def test_writers_unknown_at_the_send_are_no_sign():
    node = GraphStandIn()
    node.writers = []
    watch = ServerWatch(node, "planner_node")
    sent = watch.sent(SERVICE)
    node.writers = [b"first"]  # discovered after the send: not a restart
    assert watch.lost(sent) is None


def test_a_dead_servers_writer_leaving_while_the_supervisor_reports_the_same_pid_is_a_resend():
    """The request went out after a restart while only the dead server's writer was known; that
    writer's lease then expires. The supervisor's pid is the send's (the new server runs): the
    request may have gone to nobody, so it is sent again rather than the goal ended."""
    node = GraphStandIn()
    watch = ServerWatch(node, "planner_node")
    _say(node, pid=200, restarts=1)
    sent = watch.sent(SERVICE)  # only the dead server's writer is known
    node.writers = [b"new"]  # the dead one left and the new one appeared between two looks
    loss = watch.lost(sent)
    assert loss is not None and loss.resend and "pid 200" in loss.why, loss
    node.writers = []
    assert watch.lost(sent).resend
