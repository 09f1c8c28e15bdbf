# A recommended route between two network nodes on the fused travel times of one step.

std_msgs/Header header  # stamp: when the route was planned (sim time under use_sim_time) [-]
uint64 step  # control step whose link state the route was planned on [step]
string origin  # origin node id, e.g. "12" [-]
string destination  # destination node id, e.g. "8" [-]
bool reachable  # false when no path exists (all arrays empty, eta_s NaN) [-]
string[] node_ids  # nodes of the route in order, origin first [-]
string[] link_ids  # links of the route in order [-]
float64[] link_travel_times  # expected travel time on each link of the route [s]
float64 eta_s  # expected total travel time, the sum of link_travel_times [s]
