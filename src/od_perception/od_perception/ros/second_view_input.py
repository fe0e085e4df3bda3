"""The second camera's cloud for perception_node: the newest one, turned into a fusion view.

/camera2/depth/points (sensor_msgs/PointCloud2, frame ``world`` like the first camera's, sensor-data
QoS) is kept as it arrives (the last ``KEPT_CLOUDS``: the first camera's cloud of the same capture
may be processed after newer second clouds have arrived); ``view_for`` makes the
od_perception.view_fusion.CameraView to fuse with a first-view cloud of a given stamp from the kept
cloud stamped nearest to it, waiting up to ``MATCH_WAIT_S`` for one stamped no earlier than the
first cloud when all kept ones are older (the two clouds of a capture arrive on two topics, in
either order): its points, the second camera's and projector's centres
(perception parameters ``second_camera_position_m``, ``second_projector_position_m``) and the
offset of its stamp from the first cloud's (view_fusion drops it past ``max_view_offset_s``). No
second cloud yet, one in another frame or an unreadable one: no view, and a reason.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from sensor_msgs.msg import PointCloud2

from od_perception.perception_params import PerceptionParams
from od_perception.ros.cloud_reading import CloudReadError, read_xyz
from od_perception.view_fusion import CameraView

SECOND_CLOUD_TOPIC = "/camera2/depth/points"
KEPT_CLOUDS = 4
MATCH_WAIT_S = 0.5  # s, longest wait for the second cloud of the first one's capture


def _seconds(stamp) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class SecondViewInput:
    """The newest second-camera clouds (thread-safe)."""

    def __init__(self) -> None:
        self._arrived = threading.Condition()
        self._kept: deque[PointCloud2] = deque(maxlen=KEPT_CLOUDS)

    def on_cloud(self, msg: PointCloud2) -> None:
        """Subscription callback: keep ``msg`` (the oldest kept one goes)."""
        with self._arrived:
            self._kept.append(msg)
            self._arrived.notify_all()

    def view_for(self, first_stamp, params: PerceptionParams) -> tuple[list[CameraView], str | None]:
        """The view to fuse with a first cloud stamped ``first_stamp`` ([] and a reason when none)."""
        first = _seconds(first_stamp)
        with self._arrived:
            self._arrived.wait_for(lambda: any(_seconds(m.header.stamp) >= first for m in self._kept), MATCH_WAIT_S)
            kept = list(self._kept)
        if not kept:
            return [], f"no second view received on {SECOND_CLOUD_TOPIC}: the first view alone"
        msg = min(reversed(kept), key=lambda m: abs(_seconds(m.header.stamp) - first))  # ties: the newest
        if msg.header.frame_id not in ("world", ""):
            return [], f"second view in frame {msg.header.frame_id!r}, expected 'world': the first view alone"
        try:
            points = read_xyz(msg)
        except CloudReadError as exc:
            return [], f"unreadable second view: {exc}; the first view alone"
        offset = _seconds(msg.header.stamp) - first
        return [CameraView(points, np.asarray(params.second_camera_position_m, dtype=float),
                           np.asarray(params.second_projector_position_m, dtype=float), name=SECOND_CLOUD_TOPIC,
                           stamp_offset_s=offset)], None
