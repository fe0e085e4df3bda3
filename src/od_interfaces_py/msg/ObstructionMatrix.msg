# Object obstruction matrix M: values[i * cols + j] = how much object column_names[j] obstructs grasping object row_names[i].
string[] row_names                # objects grasped (rows)
string[] column_names             # obstacles (columns): the row objects, then "unknown"
float64[] values                  # row-major, len = rows * cols, dimensionless in [0, 1]
