# TTC-X on real pan-tilt cameras: the network server, the ONVIF adapter (one GotoPreset per
# set-tilt, see README "Real cameras (ONVIF)"), the predictor and one controller per camera on a
# wall-clock timer (no simulator, no lockstep). Passwords come from the environment variables
# (or files) that the cameras file names; export them before starting:
#   TTCX_ONVIF_PASSWORD=... ./ttcx launch graphs/onvif.yaml --arg cameras_file=/etc/ttcx/cameras.yaml
# The detectors (one per camera, reading the camera's RTSP stream) are started beside it.
name: onvif
description: real PTZ cameras over ONVIF, controllers on a timer
args:
  scenario: flatbush   # network the cameras belong to (shipped name or network YAML path)
  cameras_file: ""     # the adapter's cameras file (address, user, password_env, presets)
  policy: picol        # picol | static | round_robin | uniform | greedy
  task: network        # picol/greedy loss: network | route | link
  step_s: 0.0          # control period [s]; 0 = the network's step
  dwell_steps: 5       # round_robin: steps per orientation
  dashboard_host: 127.0.0.1 # the live view (docs/dashboard.md): address to listen on
  dashboard_port: 8765 # its port (0 = any free one; a taken one falls back to a free one)
  dashboard_token_file: "" # operator actions with the token in this file; "" = read-only
  dashboard_foxglove_port: -1 # Foxglove live connection on this port (-1 = off; 0 = any free)
cameras: ["1", "2", "3", "4", "5", "6"]
nodes:
  - name: network
    package: ttcx_core
    executable: network_node
    params: [ttcx_core/network.yaml]
    parameters: {scenario: "${scenario}"}
    required: true
  - name: onvif_adapter
    package: ttcx_onvif
    executable: onvif_adapter
    params: [ttcx_onvif/onvif_adapter.yaml]
    parameters: {cameras_file: "${cameras_file}", state_file: "${run_dir}/onvif_state.json"}
    required: true     # a bad cameras file stops the graph (exit 2) with the reason; with
                       # --respawn it comes back and sends the cameras back (state_file)
  - name: predictor
    package: ttcx_predictor
    executable: predictor_node
    params: [ttcx_predictor/predictor.yaml]
  - name: dashboard    # the live view; its address is printed at start (docs/dashboard.md)
    package: ttcx_dashboard
    executable: dashboard
    params: [ttcx_dashboard/dashboard.yaml]
    parameters: {host: "${dashboard_host}", port: "${dashboard_port}",
                 token_file: "${dashboard_token_file}",
                 foxglove_port: "${dashboard_foxglove_port}"}
  - name: controller_${camera_name}
    per_camera: true
    package: ttcx_controller
    executable: controller_node
    params: [ttcx_controller/controller.yaml]
    parameters: {camera_id: "${camera}", policy: "${policy}", task: "${task}",
                 trigger: timer, step_s: "${step_s}", dwell_steps: "${dwell_steps}",
                 policy_file: "${run_dir}/policies/"}
