# The TTC-X graph on the Flatbush corridor: the SUMO twin, the predictor, one controller per
# camera, in lockstep (every step waits for every controller's decision: reproducible by seed).
# Start it with:  ./ttcx launch graphs/flatbush.yaml [--num-cameras N] [--arg seed=3] ...
# (./ttcx demo runs it for a whole day); the summary lands in the run folder (--log-dir).
# Cameras seen through video: --arg vision=1,3 (or all) renders those cameras' views in the twin
# and starts a detector node per camera that counts the frames (MOG2 + ByteTrack); the others
# keep the bridge's ideal detector. Rendering and counting cost ~0.5 s per camera per step.
name: flatbush
description: Flatbush Avenue corridor, 6 pan-tilt cameras, SUMO twin in lockstep
args:
  scenario: flatbush   # shipped scenario name, network YAML path, or a user's .sumocfg
  auto_cameras: 0      # a .sumocfg: place this many cameras (highest-degree junctions)
  cameras_file: ""     # YAML with a cameras: mapping (instead of the scenario's / automatic)
  camera_placement: degree # auto_cameras: degree | busiest (most routed vehicles) | signals
  seed: 0              # run seed: demand, SUMO, and each camera's random stream
  begin_min: 0.0       # simulated start, minutes after midnight
  end_min: 1440.0      # simulated end (a whole day by default)
  mode: lockstep       # lockstep | free_run
  model: flatbush_stgp # predictor: a shipped STGP model, a checkpoint path, or "" (persistence)
  forecast_every: 5    # predictor cycle in control steps (paper: 5; 1 = forecast every minute)
  blind_after: -1      # >= 0: predictor-only baseline, observations discarded from this step
  incidents_file: ""   # YAML with an incidents: list (lane closures), e.g. for the link task
  policy: picol        # picol | lookahead | static | round_robin | uniform | greedy
  task: network        # picol/greedy loss: network | route | link
  epsilon: 0.0         # picol exploration (paper: 0 network, 0.3 route and link)
  gamma: 1.0           # picol learning rate (paper: 1)
  forget: 0.0          # picol: discount of old log-weights (0 = the paper's PiCOL)
  bonus: 0.0           # lookahead: weight of a link's staleness (0 = expected capture only)
  warmup_steps: 60     # uniformly random steps before PiCOL takes over (paper: one hour)
  origin: ""           # task=route: trip origin node (paper: 12)
  destination: ""      # task=route: trip destination node (paper: 8)
  trip_start_min: 290.0 # route planner trip mode (origin/destination set): departure minute
  vision: ""           # cameras observed by a detector node on rendered frames: "1,3", "all"
  render_fps: 5.0      # vision cameras: rendered frames per simulated second
  dashboard_host: 127.0.0.1 # the live view (docs/dashboard.md): address to listen on
  dashboard_port: 8765 # its port (0 = any free one; a taken one falls back to a free one)
  dashboard_token_file: "" # operator actions with the token in this file; "" = read-only
  dashboard_foxglove_port: -1 # Foxglove live connection on this port (-1 = off; 0 = any free)
# the camera ids come from the bridge's own scenario loader, asked before any node starts
# (--cameras narrows them, --num-cameras keeps the first N); bad input stops it here, exit 2
cameras_from:
  package: ttcx_sim_bridge
  executable: scenario_cameras
  args: ["${scenario}", "--cameras-file=${cameras_file}", "--auto-cameras=${auto_cameras}",
         "--placement=${camera_placement}"]
  user_scenario_args: {model: ""}  # a user's .sumocfg: persistence unless --arg model=<file>
use_sim_time: false   # per node below: the bridge publishes /clock, the others follow it
nodes:
  - name: sumo_bridge
    package: ttcx_sim_bridge
    executable: sumo_bridge
    params: [ttcx_sim_bridge/sumo_bridge.yaml]
    parameters: {scenario: "${scenario}", seed: "${seed}", begin_min: "${begin_min}",
                 end_min: "${end_min}", mode: "${mode}", min_truth_subscribers: 1,
                 incidents_file: "${incidents_file}", render_cameras: "${vision}",
                 render_fps: "${render_fps}", snapshot_dir: "${run_dir}/bridge_state",
                 cameras_file: "${cameras_file}", auto_cameras: "${auto_cameras}",
                 camera_placement: "${camera_placement}", controllers: "${camera_ids}",
                 output_dir: "${run_dir}/sumo"}  # a .sumocfg's own outputs: the run folder
    # the day is over when the bridge exits: the graph shuts down; with --respawn a killed
    # bridge is respawned and resumes its newest snapshot (see docs/operations.md)
    required: true
  - name: detector_${camera_name}
    per_camera: "${vision}"
    package: ttcx_detector
    executable: detector_node
    params: [ttcx_detector/detector.yaml]
    parameters: {camera_id: "${camera}", image_topic: "/ttcx/camera_${camera_name}/image",
                 presets_from_twin: true, fps: "${render_fps}", origin_min: "${begin_min}",
                 interval_s: 60.0, use_sim_time: true}
  - name: predictor
    package: ttcx_predictor
    executable: predictor_node
    params: [ttcx_predictor/predictor.yaml]
    parameters: {use_sim_time: true, model_path: "${model}", forecast_every: "${forecast_every}",
                 blind_after_step: "${blind_after}"}
  - name: monitor      # writes summary.json / summary.png into the run folder at the end
    package: ttcx_sim_bridge
    executable: monitor
    params: [ttcx_sim_bridge/monitor.yaml]
    parameters: {output_dir: "${run_dir}", title: "TTC-X on ${scenario}, seed ${seed}",
                 use_sim_time: true}
  - name: route_planner # plan_route service; with origin/destination: the re-planned trip
    package: ttcx_controller
    executable: route_planner
    params: [ttcx_controller/route_planner.yaml]
    parameters: {trip_origin: "${origin}", trip_destination: "${destination}",
                 trip_start_min: "${trip_start_min}", use_sim_time: true}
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
    parameters: {camera_id: "${camera}", seed: "${seed}", use_sim_time: true,
                 policy: "${policy}", task: "${task}", epsilon: "${epsilon}", gamma: "${gamma}",
                 forget: "${forget}", bonus: "${bonus}", warmup_steps: "${warmup_steps}", origin: "${origin}",
                 destination: "${destination}",
                 policy_file: "${run_dir}/policies/"}  # resumed after a respawn (--respawn)
