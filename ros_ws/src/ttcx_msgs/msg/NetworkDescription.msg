# The road network the graph runs on: nodes, directed links, cameras and their orientations.
# Published once by the simulator (or the deployment's network server) on a reliable,
# transient-local topic and served by GetNetwork, so late joiners get it.

std_msgs/Header header  # stamp: when the description was published [-]
string name  # scenario name, e.g. "flatbush" [-]
string fingerprint  # sha256 of nodes, links and orientations; models check it at load [-]
float64 step_s  # control step length [s]
NodeSpec[] nodes  # every node [-]
LinkSpec[] links  # every directed link; this order is the link order of LinkState [-]
CameraSpec[] cameras  # every pan-tilt camera [-]
bool lefthand  # traffic keeps left (a SUMO net with lefthand="true"): drawn on the left [-]
