# A point cluster that matched no catalogue model: treated as an obstacle.
geometry_msgs/Point center        # axis-aligned bounding-box centre in world, metres
geometry_msgs/Vector3 half_extents  # bounding-box half sizes along world x, y, z, metres
uint32 num_points                 # points in the cluster
