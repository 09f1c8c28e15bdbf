# A directed road link between two network nodes (intersections).

string id  # "from-to" node ids, e.g. "1-2" [-]
string from_node  # upstream node id [-]
string to_node  # downstream node id [-]
float64 length_m  # length along the road [m]
uint32 lanes  # number of lanes [lanes]
float64 speed_limit  # posted speed limit [m/s]
string[] sumo_edges  # SUMO edge ids that make up the link, in order; empty off-simulator [-]
