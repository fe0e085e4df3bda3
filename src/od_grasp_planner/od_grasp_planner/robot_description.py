"""ABB IRB 120 and simplified Robotiq 2F-140: the numbers every package shares.

Kinematics from the ROS-Industrial abb_irb120_support model (see the project's robot notes):
joint i sits at JOINT_ORIGINS[i] (metres, in link i-1's frame at zero angles, all frames aligned
with the base: x forward, z up) and turns about JOINT_AXES[i]. The flange is link 6's frame (x along
the flange normal = approach). The gripper tip frame (centre between the finger pads) lies
TOOL_OFFSET_M along the flange x axis; tip axes: x approach, y finger closing direction.

Gripper model (tip frame, metres): a palm box from the flange (x = -TOOL_OFFSET_M) to the finger
base (x = -FINGER_LENGTH_M + FINGERTIP_AHEAD_M), and two finger boxes whose inner faces sit at
y = +/- opening / 2, from the finger base to FINGERTIP_AHEAD_M ahead of the tip.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
LINK_NAMES = ("base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6")
JOINT_ORIGINS = np.array(
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.290], [0.0, 0.0, 0.270], [0.0, 0.0, 0.070], [0.302, 0.0, 0.0], [0.072, 0.0, 0.0]]
)
JOINT_AXES = np.array(
    [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
)
JOINT_LOWER = np.array([-2.87979, -1.91986, -1.91986, -2.79253, -2.094395, -6.98132])
JOINT_UPPER = np.array([2.87979, 1.91986, 1.22173, 2.79253, 2.094395, 6.98132])
JOINT_MAX_VELOCITY = np.array([4.36332, 4.36332, 4.36332, 5.58505, 5.58505, 7.33038])  # rad/s
LINK_MASSES = (6.215, 3.067, 3.909, 2.944, 1.328, 0.546, 0.137)  # kg

# Home and drop configurations (rad). Home as in the authors' simulation. Drop: joint 1 at 90
# degrees like theirs, with the arm raised so the tip is at (0, 0.40, 0.37) m pointing down: a held
# object (up to 0.21 m long) hangs clear of the floor, the base and the table.
HOME_JOINTS = np.array([0.0, -0.52, 1.13, 0.0, 0.52, 0.0])
DROP_JOINTS = np.array([np.pi / 2, 0.0, 0.0, 0.0, 1.2, 0.0])

# Collision boxes per link, (min xyz, max xyz) in the link's own frame (metres), from the
# ROS-Industrial collision meshes' bounding boxes.
LINK_BOXES = {
    "base_link": ((-0.2175, -0.093, 0.000), (0.0927, 0.093, 0.1663)),
    "link_1": ((-0.1141, -0.1151, 0.1493), (0.1127, 0.1149, 0.3574)),
    "link_2": ((-0.0771, -0.1186, -0.0849), (0.0771, 0.1174, 0.3328)),
    "link_3": ((-0.096, -0.059, -0.0538), (0.161, 0.0629, 0.1449)),
    "link_4": ((0.1437, -0.0671, -0.0488), (0.3467, 0.0662, 0.0646)),
    "link_5": ((-0.0701, -0.0376, -0.0439), (0.0706, 0.0376, 0.0439)),
    "link_6": ((-0.0133, -0.0209, -0.021), (0.0003, 0.021, 0.0211)),
}

# Gripper (Robotiq 2F-140, simplified): metres, tip frame unless said otherwise.
TOOL_OFFSET_M = 0.205  # tip frame origin along the flange x axis
MAX_OPENING_M = 0.140  # full stroke between the finger pads
FINGER_TRAVEL_M = MAX_OPENING_M / 2  # each prismatic finger: 0 (open) .. 0.07 (closed)
FINGER_LENGTH_M = 0.120  # along the approach, fingertip to finger base
FINGERTIP_AHEAD_M = 0.035  # fingertip beyond the tip-frame origin (pad half length)
FINGER_THICKNESS_M = 0.010  # along y, outside the inner pad face
FINGER_WIDTH_M = 0.030  # along z (pad width)
PALM_HALF_Y_M = 0.085
PALM_HALF_Z_M = 0.0375
APPROACH_DISTANCE_M = 0.05  # pre-grasp stands this far back along the approach

GRIPPER_JOINT_NAMES = ("finger_left_joint", "finger_right_joint")


def gripper_boxes(opening_m: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The gripper as boxes in the tip frame: [(centre (3,), half_extents (3,)), ...].

    Order: palm, left finger (+y), right finger (-y). ``opening_m`` is the distance between
    the inner pad faces, clipped to [0, MAX_OPENING_M].
    """
    w = float(np.clip(opening_m, 0.0, MAX_OPENING_M))
    finger_back = FINGERTIP_AHEAD_M - FINGER_LENGTH_M
    palm_half_x = (finger_back + TOOL_OFFSET_M) / 2
    palm = (np.array([finger_back - palm_half_x, 0.0, 0.0]), np.array([palm_half_x, PALM_HALF_Y_M, PALM_HALF_Z_M]))
    half_finger = np.array([FINGER_LENGTH_M / 2, FINGER_THICKNESS_M / 2, FINGER_WIDTH_M / 2])
    cx = FINGERTIP_AHEAD_M - FINGER_LENGTH_M / 2
    cy = w / 2 + FINGER_THICKNESS_M / 2
    return [palm, (np.array([cx, cy, 0.0]), half_finger), (np.array([cx, -cy, 0.0]), half_finger.copy())]
