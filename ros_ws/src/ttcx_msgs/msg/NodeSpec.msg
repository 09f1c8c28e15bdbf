# A network node: an intersection or a boundary (origin/destination) node.

uint8 KIND_INTERSECTION=0  # an inner intersection [-]
uint8 KIND_BOUNDARY=1  # where traffic enters or leaves the network [-]

string id  # node id, e.g. "1" or "70" [-]
uint8 kind  # one of KIND_* [-]
float64 x  # easting in the scenario's planar frame [m]
float64 y  # northing in the scenario's planar frame [m]
