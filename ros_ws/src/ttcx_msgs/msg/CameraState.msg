# What a pan-tilt camera (simulated or real) reports about itself: where it points, whether it
# is moving or down, and which command put it there.

uint8 STATE_READY=0  # holding an orientation and observing [-]
uint8 STATE_SLEWING=1  # moving to a new orientation; observes nothing [-]
uint8 STATE_DOWN=2  # not answering or failed; its links are unobserved [-]

std_msgs/Header header  # stamp: time of the report (sim time under use_sim_time) [-]
string camera_id  # camera id, e.g. "1" [-]
uint8 state  # one of STATE_* [-]
int32 orientation  # orientation held, or being moved to while slewing [index]
uint32 num_orientations  # size of this camera's action set [count]
string[] covered_link_ids  # links the orientation covers [-]
float64 slew_remaining_s  # time until the move completes; 0 when ready [s]
float64[] probabilities  # policy probabilities of the command that chose the orientation [1]
