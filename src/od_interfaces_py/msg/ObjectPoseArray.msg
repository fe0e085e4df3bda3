# All objects seen in one acquisition.
std_msgs/Header header            # stamp = acquisition time of the source cloud; frame_id = "world" (robot base)
ObjectPose[] objects              # recognised objects
UnknownObject[] unknown           # unrecognised clusters (obstacles)
