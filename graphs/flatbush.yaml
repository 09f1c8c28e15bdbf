# The TTC-X graph on the Flatbush corridor: network server, predictor, one controller per camera.
# Start it with:  ./ttcx launch graphs/flatbush.yaml [--num-cameras N] [--duration S] ...
# The SUMO bridge (issue 3) and the detectors (issue 6) join this file as they land.
name: flatbush
description: Flatbush Avenue corridor, 6 pan-tilt cameras
args:
  scenario: flatbush   # shipped scenario name or network YAML path
  seed: 0              # run seed; each camera derives its own random stream from it
  step_s: 60.0         # control step [s] (simulated time once the bridge publishes /clock)
cameras: ["1", "2", "3", "4", "5", "6"]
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
    parameters: {step_s: "${step_s}"}
  - name: controller_${camera}
    per_camera: true
    package: ttcx_controller
    executable: controller_node
    params: [ttcx_controller/controller.yaml]
    parameters: {camera_id: "${camera}", seed: "${seed}", step_s: "${step_s}"}
