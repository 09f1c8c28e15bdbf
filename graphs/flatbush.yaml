# The TTC-X graph on the Flatbush corridor: network server, predictor, one controller per camera.
# Start it with:  ./ttcx launch graphs/flatbush.yaml [--num-cameras N] [--duration S] ...
# The SUMO bridge (issue 3) and the detectors (issue 6) join this file as they land.
name: flatbush
description: Flatbush Avenue corridor, 6 pan-tilt cameras
scenario: flatbush
cameras: ["1", "2", "3", "4", "5", "6"]
seed: 0
use_sim_time: false
nodes:
  - name: network
    package: ttcx_sim_bridge
    executable: network_node
    params: [ttcx_sim_bridge/network.yaml]
    parameters: {scenario: "${scenario}"}
    respawn: true
  - name: predictor
    package: ttcx_predictor
    executable: predictor_node
    params: [ttcx_predictor/predictor.yaml]
  - name: controller_${camera}
    per_camera: true
    package: ttcx_controller
    executable: controller_node
    params: [ttcx_controller/controller.yaml]
    parameters: {camera_id: "${camera}", seed: "${seed}"}
