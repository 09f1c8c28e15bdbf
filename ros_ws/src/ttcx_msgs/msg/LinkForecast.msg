# A K-step forecast of every link's volume made by the predictor at one step. The volumes
# array is row-major [horizon, len(link_ids)]: volumes[k * len(link_ids) + i] is link i,
# k + 1 forecast steps after the issue step.

std_msgs/Header header  # stamp: when the forecast was issued (sim time under use_sim_time) [-]
uint64 step  # control step at which the forecast was issued [step]
float64 forecast_step_s  # length of one forecast step (paper: 300 s) [s]
uint32 horizon  # number of forecast steps K [step]
uint32 history_steps  # forecast steps of history the model had; below K during warm-up [step]
bool warmup  # true while history_steps < K: the forecast used what it had [-]
string model  # model that produced it, e.g. "stgp" or "persistence" [-]
string[] link_ids  # every forecast link as "from-to" node ids [-]
float64[] volumes  # forecast flow, row-major [horizon, len(link_ids)] [veh/h]
