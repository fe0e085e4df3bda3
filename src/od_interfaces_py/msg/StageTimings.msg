# Wall-clock time of each planning stage, seconds.
float64 candidates                # candidate selection
float64 obstruction               # obstruction analysis
float64 order                     # order planning (branch and bound)
float64 configuration             # configuration planning (IK, collision, motion planning)
float64 total                     # whole planning call
