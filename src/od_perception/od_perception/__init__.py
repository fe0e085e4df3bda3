"""od_perception: object ids and poses from a depth point cloud (open3d), and the perception node."""
