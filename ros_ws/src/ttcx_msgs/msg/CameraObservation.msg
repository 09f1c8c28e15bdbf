# One camera's observation of the links its current orientation covers, over one interval
# (one control step). Published by a detector (vision) or by the simulator's ideal detector;
# any other fixed sensor (e.g. a loop detector) publishes the same message with its own source.
# The arrays are parallel: element i of every array belongs to link_ids[i]. While the camera
# slews it observes nothing: slewing is true and the arrays are empty.

uint8 SOURCE_IDEAL=0  # ground truth from the simulator's ideal detector [-]
uint8 SOURCE_VISION=1  # counted by the video detector [-]
uint8 SOURCE_FIXED=2  # an inductive loop or another fixed sensor [-]

std_msgs/Header header  # stamp: end of the interval (sim time under use_sim_time) [-]
string camera_id  # camera or sensor id, e.g. "1" [-]
uint8 source  # one of SOURCE_* [-]
uint64 step  # control step this interval closes, 0-based from the start of the run [step]
float64 interval_s  # length of the observed interval [s]
int32 orientation  # orientation index the camera held; -1 for a fixed sensor [index]
bool slewing  # true when the camera moved during the interval, so nothing was observed [-]
string[] link_ids  # observed links as "from-to" node ids, e.g. "1-2" [-]
float64[] volumes  # flow per link over the interval [veh/h]
float64[] speeds  # mean speed per link; NaN when no vehicle was seen [m/s]
uint32[] counts  # vehicles counted per link over the interval [veh]
