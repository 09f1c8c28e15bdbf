# Test graph: the network server and one controller (round robin, fast steps).
name: two-nodes
args:
  scenario: flatbush
cameras: ["1"]
nodes:
  - name: network
    package: ttcx_core
    executable: network_node
    params: [ttcx_core/network.yaml]
    parameters: {scenario: "${scenario}"}
  - name: controller_${camera}
    per_camera: true
    package: ttcx_controller
    executable: controller_node
    params: [ttcx_controller/controller.yaml]
    parameters: {camera_id: "${camera}", step_s: 0.2, policy: round_robin}
