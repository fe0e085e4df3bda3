"""An rclpy ActionClient safe to call from a thread other than the one executing its responses.

rclpy 7.1 (Jazzy) registers a request's future only after sending it, without a lock; when the
executor takes the response in between, it logs "Ignoring unexpected goal response" and the
future never completes (seen here under load). This subclass holds one lock while sending a
request and registering its future, and while the executor matches responses to futures.
Feedback callbacks run outside the lock.
"""

from __future__ import annotations

import threading

from rclpy.action import ActionClient


class SafeActionClient(ActionClient):
    def __init__(self, *args, **kwargs):
        self._race_lock = threading.RLock()
        super().__init__(*args, **kwargs)

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        with self._race_lock:
            return super().send_goal_async(goal, feedback_callback, goal_uuid)

    def _cancel_goal_async(self, goal_handle):
        with self._race_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._race_lock:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        feedback = taken_data.pop("feedback", None) if isinstance(taken_data, dict) else None
        with self._race_lock:
            await super().execute(taken_data)
        if feedback is not None:
            await super().execute({"feedback": feedback})
