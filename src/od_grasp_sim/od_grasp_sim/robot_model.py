"""The IRB 120 + simplified 2F-140 as a pybullet multibody: joint indices, state, motor commands.

Frames: world = robot base frame (the base is fixed at the origin). Arm joints in radians, finger
joints in metres (0 = open .. FINGER_TRAVEL_M = closed); the opening between the pads is
MAX_OPENING_M - q_left - q_right. Link poses are the URDF link frames (pybullet's
``worldLinkFramePosition``), not centres of mass.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from od_grasp_planner import robot_description as rd
from od_grasp_planner.transforms import make_transform, quaternion_to_matrix
from od_grasp_sim.urdf_generation import FINGER_LINKS, PALM_LINK, TOOL_TIP_LINK, robot_urdf_path

ARM_FORCE_LIMITS_NM = np.array([400.0, 400.0, 200.0, 50.0, 50.0, 30.0])


class RobotModel:
    """The robot loaded into one pybullet client.

    Args:
        client: pybullet physics client id.
        urdf_path: URDF to load (default: the committed assets/irb120_2f140.urdf).
        arm_force_limits_nm: (6,) maximum motor torques, N m.
    """

    def __init__(self, client: int, urdf_path: str | Path | None = None, arm_force_limits_nm=ARM_FORCE_LIMITS_NM):
        self.client = client
        path = str(urdf_path if urdf_path is not None else robot_urdf_path())
        self.body_id = p.loadURDF(path, [0, 0, 0], [0, 0, 0, 1], useFixedBase=True, physicsClientId=client)
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        for j in range(p.getNumJoints(self.body_id, physicsClientId=client)):
            info = p.getJointInfo(self.body_id, j, physicsClientId=client)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        missing = [n for n in (*rd.JOINT_NAMES, *rd.GRIPPER_JOINT_NAMES) if n not in joints]
        if missing:
            raise ValueError(f"robot URDF {path} lacks joints {missing}")
        self.arm_joints = [joints[n] for n in rd.JOINT_NAMES]
        self.finger_joints = [joints[n] for n in rd.GRIPPER_JOINT_NAMES]
        self.link_index = links
        self.tool_tip_link = links[TOOL_TIP_LINK]
        self.palm_link = links[PALM_LINK]
        self.finger_links = [links[n] for n in FINGER_LINKS]
        self.arm_force_limits_nm = np.asarray(arm_force_limits_nm, dtype=float)
        self.reset_joints(rd.HOME_JOINTS)
        self.reset_fingers(0.0, 0.0)

    # --- state -------------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        """(6,) arm joint angles, radians."""
        states = p.getJointStates(self.body_id, self.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def joint_velocities(self) -> np.ndarray:
        """(6,) arm joint velocities, rad/s."""
        states = p.getJointStates(self.body_id, self.arm_joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def finger_positions(self) -> np.ndarray:
        """(2,) finger joint positions (left, right), metres of travel from open."""
        states = p.getJointStates(self.body_id, self.finger_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_velocities(self) -> np.ndarray:
        """(2,) finger joint velocities, m/s (positive = closing)."""
        states = p.getJointStates(self.body_id, self.finger_joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def opening_m(self) -> float:
        """Distance between the inner pad faces, metres."""
        return float(rd.MAX_OPENING_M - self.finger_positions().sum())

    def link_pose(self, link: int) -> np.ndarray:
        """4x4 world_from_link of a link index (URDF link frame)."""
        state = p.getLinkState(self.body_id, link, computeForwardKinematics=True, physicsClientId=self.client)
        return make_transform(quaternion_to_matrix(np.array(state[5])), np.array(state[4]))

    def world_from_tip(self) -> np.ndarray:
        """4x4 pose of the tool_tip frame (x approach, y closing) in the world."""
        return self.link_pose(self.tool_tip_link)

    # --- teleport (no dynamics) --------------------------------------------------------------
    def reset_joints(self, q: np.ndarray) -> None:
        """Teleport the arm to ``q`` (6,) radians, zero velocity, and hold it there."""
        q = _check_joints(q)
        for j, qi in zip(self.arm_joints, q, strict=True):
            p.resetJointState(self.body_id, j, float(qi), 0.0, physicsClientId=self.client)
        self.command_arm(q)

    def reset_fingers(self, left_m: float, right_m: float) -> None:
        """Teleport the fingers (metres of travel from open) and hold them there."""
        for j, qi in zip(self.finger_joints, (left_m, right_m), strict=True):
            qi = float(np.clip(qi, 0, rd.FINGER_TRAVEL_M))
            p.resetJointState(self.body_id, j, qi, 0.0, physicsClientId=self.client)
        self.command_fingers(np.array([left_m, right_m]), force_n=40.0, max_velocity_m_s=0.1)

    # --- motor commands (take effect on the next steps) --------------------------------------
    def command_arm(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Position-control target ``q`` (6,) rad with feed-forward velocity ``qd`` (6,) rad/s."""
        qd = np.zeros(6) if qd is None else np.asarray(qd, dtype=float)
        for j, qi, vi, force, vmax in zip(
            self.arm_joints, q, qd, self.arm_force_limits_nm, rd.JOINT_MAX_VELOCITY, strict=True
        ):
            p.setJointMotorControl2(
                self.body_id,
                j,
                p.POSITION_CONTROL,
                targetPosition=float(qi),
                targetVelocity=float(vi),
                force=float(force),
                maxVelocity=float(vmax),
                positionGain=0.3,
                velocityGain=1.0,
                physicsClientId=self.client,
            )

    def command_fingers(self, targets_m: np.ndarray, force_n: float, max_velocity_m_s: float) -> None:
        """Position-control the fingers to ``targets_m`` (2,) metres with a force limit (N) and speed limit (m/s)."""
        self.finger_command = (np.array(targets_m, dtype=float), float(force_n), float(max_velocity_m_s))
        for j, target in zip(self.finger_joints, targets_m, strict=True):
            p.setJointMotorControl2(
                self.body_id,
                j,
                p.POSITION_CONTROL,
                targetPosition=float(np.clip(target, 0, rd.FINGER_TRAVEL_M)),
                force=float(force_n),
                maxVelocity=float(max_velocity_m_s),
                positionGain=0.5,
                velocityGain=1.0,
                physicsClientId=self.client,
            )

    def touching(self, body_id: int, links: list[int] | None = None, within_m: float = 0.001) -> list[int]:
        """Robot link indices (among ``links``, default all) in contact with body ``body_id``:
        contact points at most ``within_m`` apart (Bullet also keeps points up to its breaking
        threshold, about 2 cm, that are not touching)."""
        contacts = p.getContactPoints(self.body_id, body_id, physicsClientId=self.client)
        found = {c[3] for c in contacts if c[8] <= within_m}
        return sorted(found if links is None else found.intersection(links))


def _check_joints(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise ValueError(f"arm joint vector must be 6 finite numbers (radians), got shape {q.shape}")
    return q
