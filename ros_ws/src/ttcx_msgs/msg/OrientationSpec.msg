# One orientation (preset) of a pan-tilt camera: the road it faces and the links it covers.

int32 index  # orientation index within its camera, 0-based [index]
string name  # human name, e.g. "north: Flatbush Ave to node 2" [-]
string[] link_ids  # links covered while the camera holds this orientation [-]
