"""od_grasp_planner: the obstruction-degree grasp planning core (no ROS) and its ROS adapters."""

__all__ = ["__version__"]
__version__ = "0.1.0"
