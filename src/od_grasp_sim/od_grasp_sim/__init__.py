"""od_grasp_sim: pybullet IRB 120 world, scenes, headless benchmark, and the sim node."""
