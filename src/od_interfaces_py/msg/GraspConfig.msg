# One planned grasp configuration.
string object_name                # catalogue name of the object grasped
int32 grasp_id                    # index in that object's offline grasp database
geometry_msgs/Pose tip_pose       # gripper tip frame at the grasp (x approach, y closing) in world, metres
geometry_msgs/Pose pregrasp_pose  # tip frame at the pre-grasp (approach_distance back along x) in world, metres
float64 roll                      # roll about the approach axis, radians
float64 opening                   # finger opening before closing (distance between pads), metres
float64 score                     # relative pose score S(P), dimensionless
float64 obstruction               # total obstruction degree T(P) = sum_j OD(P, j), dimensionless
float64 approach_distance         # straight approach length, metres
string[] joint_names              # arm joint names, joint_1 .. joint_6
float64[] joint_goal              # arm joint positions at the pre-grasp, radians
float64[] grasp_joints            # arm joint positions at the grasp (end of the approach), radians
