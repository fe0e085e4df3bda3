"""Shared pytest fixtures: the ../shared reference data, and a ROS graph harness.

ROS tests run with discovery on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and a
per-run ROS_DOMAIN_ID, so parallel runs do not see each other. Node processes start in their
own process groups and stop with SIGINT, then SIGTERM, then SIGKILL; readiness is always
waited for on the ROS graph, never with sleeps.
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
PUBLISHED_SCENES = SHARED / "scenes" / "zhao2021"

# Every process started from the tests (and rclpy inside pytest) stays on this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))


def published_scene_files(n_objects: int) -> list[Path]:
    """The authors' published scene files for N objects, sorted by number; skip when absent."""
    directory = PUBLISHED_SCENES / str(n_objects)
    if not directory.is_dir():
        pytest.skip(f"published scenes not available ({directory} is absent)")
    return sorted(directory.glob("*.txt"), key=lambda p: int(p.stem))


@pytest.fixture(scope="session")
def catalogue():
    from od_grasp_planner.object_catalogue import load_catalogue

    return load_catalogue()


@pytest.fixture(scope="session")
def database(catalogue, tmp_path_factory):
    """The grasp database, generated into a per-run cache (never the user's)."""
    from od_grasp_planner.grasp_database import GraspDatabase

    return GraspDatabase.load(catalogue, cache_dir=tmp_path_factory.mktemp("grasps"))


@pytest.fixture
def world(catalogue):
    """A fresh headless pybullet world with the robot, closed afterwards."""
    from od_grasp_sim.bullet_world import BulletWorld

    w = BulletWorld(catalogue)
    yield w
    w.close()


def scene_object(name: str, rotation, position):
    """A SceneObject from a 3x3 rotation and a position (metres)."""
    import numpy as np

    from od_grasp_planner.scene_files import SceneObject
    from od_grasp_planner.transforms import make_transform, matrix_to_pose

    return SceneObject(name, matrix_to_pose(make_transform(rotation, np.asarray(position, dtype=float))))


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    return int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="session")
def ros_context():
    """rclpy initialised once for the session, with stale shared-memory files removed first.

    The test process publishes clouds (replays) as od-bag play does, with the large-data Fast DDS
    profile (large_data_transport.py): with the default 512 KB shared-memory segment a 0.8 MB cloud
    goes out as UDP fragments, and on a loaded machine every one of 40 resends to a replay graph's
    perception_node was lost (test_bags, 2026-12-16). The profile is read once, when rclpy.init
    creates this process's participant with its first node; the nodes the tests start do not
    inherit it.
    """
    rclpy = pytest.importorskip("rclpy")
    from od_grasp_planner.ros.large_data_transport import ENV, use_large_data_profile
    from od_grasp_planner.ros.process_supervision import remove_stale_shm_files

    remove_stale_shm_files()
    set_here = use_large_data_profile() is not None
    rclpy.init()
    rclpy.create_node(f"test_participant_{os.getpid()}").destroy_node()  # the participant, with the profile
    if set_here:
        os.environ.pop(ENV, None)
    yield rclpy
    rclpy.try_shutdown()


def spun_in_background(node, executor):
    """Generator for a fixture: ``node`` spun by ``executor`` in a daemon thread while the test runs;
    afterwards the executor is shut down and the node destroyed."""
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=5.0)
    node.destroy_node()


@pytest.fixture
def client_node(ros_context):
    """A test-side node spun by a MultiThreadedExecutor in a background thread."""
    from rclpy.executors import MultiThreadedExecutor

    node = ros_context.create_node(f"test_client_{os.getpid()}_{threading.get_ident() % 10000}")
    yield from spun_in_background(node, MultiThreadedExecutor(num_threads=2))


@pytest.fixture
def node_processes(tmp_path, ros_domain_id):
    """Factory: start node processes (python -m module ...) in their own process groups.

    Usage: ``proc = node_processes("sim", "od_grasp_sim.ros.sim_node", "--ros-args", ...)``.
    All are stopped (SIGINT -> SIGTERM -> SIGKILL) at teardown; their logs are printed on failure.
    """
    from od_grasp_planner.ros.process_supervision import NodeProcess, remove_stale_shm_files, ros_environment

    started: list[NodeProcess] = []

    def start(name: str, module: str, *args: str) -> NodeProcess:
        proc = NodeProcess(
            name, [sys.executable, "-m", module, *args], ros_environment(ros_domain_id), tmp_path / f"{name}.log"
        )
        proc.start()
        started.append(proc)
        return proc

    yield start
    for proc in reversed(started):
        code = proc.stop()
        if code not in (0, -2, 130, None):
            print(f"--- {proc.name} exited {code}; log tail:\n{proc.log_tail(40)}")
    remove_stale_shm_files()
