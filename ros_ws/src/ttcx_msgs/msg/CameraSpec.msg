# A pan-tilt camera mounted at a network node and its action set (orientations).

string camera_id  # camera id, e.g. "1" [-]
string node_id  # node the camera is mounted at [-]
OrientationSpec[] orientations  # the orientations it can take, index i at position i [-]
float64 slew_time_s  # time a move between orientations takes; nothing is observed meanwhile [s]
float64 min_dwell_s  # shortest time between two accepted moves [s]
