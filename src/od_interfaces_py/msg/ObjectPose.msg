# One recognised object instance.
int32 id                          # catalogue id (config/objects.yaml), > 0
string name                       # catalogue name, e.g. "leshi"
geometry_msgs/Pose pose           # object frame (primitive centre; cylinder axis = z) in the header's frame (world), metres, quaternion x-y-z-w
float64 fitness                   # registration fitness in [0, 1] (fraction of model points with a scene inlier); 1.0 for ground truth
float64 inlier_rmse               # registration inlier RMSE, metres; 0.0 for ground truth
