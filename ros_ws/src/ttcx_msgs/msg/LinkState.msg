# The state of every link of the network at one control step. Two publishers use it: the
# simulator's ground truth (evaluation topic, ground_truth true) and the predictor's fused state
# s^f = s^c + s_hat * (1 - a), in which each link says whether its value was observed by a
# camera, predicted by the model, or fused from both. Arrays are parallel to link_ids.

uint8 STATUS_OBSERVED=0  # value measured in this step [-]
uint8 STATUS_PREDICTED=1  # value forecast by the predictor, no measurement this step [-]
uint8 STATUS_FUSED=2  # measurement and forecast combined [-]
uint8 STATUS_UNKNOWN=3  # neither measured nor predictable yet (warm-up); values are NaN [-]

std_msgs/Header header  # stamp: end of the step (sim time under use_sim_time) [-]
uint64 step  # control step, 0-based from the start of the run [step]
float64 interval_s  # length of one control step [s]
bool ground_truth  # true for the simulator's ground truth, false for an estimate [-]
bool warmup  # true while the predictor has fewer than K steps of history [-]
string[] link_ids  # every link of the network as "from-to" node ids [-]
float64[] volumes  # flow per link [veh/h]
float64[] speeds  # space-mean speed per link; NaN when unknown [m/s]
float64[] travel_times  # time to traverse each link; NaN when unknown [s]
uint8[] statuses  # one of STATUS_* per link [-]
