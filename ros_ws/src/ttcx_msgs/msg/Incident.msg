# A lane-closure incident on one link, from a start time for a duration.

uint8 KIND_LANE_CLOSURE=0  # lanes closed to all vehicles [-]

string incident_id  # unique id; empty in a request lets the simulator assign one [-]
uint8 kind  # one of KIND_* [-]
string link_id  # affected link as "from-to" node ids [-]
int32[] lanes  # closed lane indices, 0 = rightmost; empty closes every lane [index]
float64 start_s  # start, simulation time from the start of the scenario [s]
float64 duration_s  # how long the closure lasts [s]
