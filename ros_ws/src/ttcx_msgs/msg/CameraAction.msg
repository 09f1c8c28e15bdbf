# A controller's decision for its camera at one step: the orientation it chose, the links that
# orientation covers and the policy probabilities it was drawn from. The joint action of the
# network is the set of these messages for one step.

std_msgs/Header header  # stamp: when the decision was made (sim time under use_sim_time) [-]
string camera_id  # camera this decision is for [-]
uint64 step  # control step the decision applies to [step]
int32 orientation  # chosen orientation index, 0-based [index]
string[] covered_link_ids  # links the chosen orientation covers [-]
float64[] probabilities  # policy probability of each orientation, sums to 1 [1]
string policy  # policy that decided, e.g. "picol", "static", "round_robin" [-]
