# All objects seen in one acquisition.
# status: whether the source cloud could be perceived at all (nav2-style constants; the numbers of
# od_perception.cloud_admission.PerceptionStatus). OK with no objects = an empty table; any other
# status = nothing could be seen (objects and unknown are then empty): re-observe, do not believe
# the table empty. Ground truth (sim_node) is always OK.
uint8 OK=0                        # perceived (no objects then means an empty table)
uint8 EMPTY_CLOUD=1               # the cloud had no points
uint8 NO_VALID_POINTS=2           # every point NaN or infinite
uint8 TOO_FEW_POINTS=3            # fewer than min_cloud_points points in the workspace
uint8 NO_TABLE=4                  # no table plane found
uint8 CLOUD_TOO_LARGE=5           # more points than max_cloud_points: dropped
std_msgs/Header header            # stamp = acquisition time of the source cloud; frame_id = "world" (robot base)
uint8 status                      # one of the constants above
string message                    # for people: why the cloud could not be perceived (empty when OK)
ObjectPose[] objects              # recognised objects
UnknownObject[] unknown           # unrecognised clusters (obstacles)
