sumo_bridge:
  ros__parameters:
    scenario: flatbush        # shipped scenario name, network YAML path, or a .sumocfg
    cameras_file: ""          # YAML with a cameras: mapping (overrides the scenario's)
    auto_cameras: 0           # .sumocfg without cameras_file: place this many automatically
    camera_placement: degree  # auto_cameras: degree (highest-degree junctions) | busiest
    seed: 0                   # demand and SUMO seed
    step_s: 60.0              # control step [s]
    begin_min: 0.0            # start, minutes after midnight
    end_min: 1440.0           # end, minutes after midnight
    peak_inflow: 2400.0       # network inflow at the peak hours [veh/h]
    meso: false               # mesoscopic model (faster, coarser)
    mode: lockstep            # lockstep (experiments) | free_run (demos)
    real_time_factor: 60.0    # free_run: simulated seconds per wall second (0 = flat out)
    lockstep_timeout_s: 5.0   # lockstep: wall seconds to wait for each step's decisions
    lockstep_min_step_s: 0.0  # lockstep: at least this many wall seconds per step (watching, fuzzing)
    lockstep_hold: false      # lockstep: obey /ttcx/lockstep_hold (test harnesses: drill, fuzzer)
    simulate_ahead: true      # lockstep: SUMO runs step t+1 while it is decided (same run, shorter day)
    startup_timeout_s: 60.0   # lockstep: wall seconds to wait for the graph at start
    controllers: [""]         # cameras lockstep waits for; [""] = every camera
    wait_for_predictor: true  # lockstep: wait for the predictor (its fused-state publisher)
    min_truth_subscribers: 0  # lockstep: also wait for this many ground-truth subscribers
    incidents_file: ""        # YAML with incidents: [{link, lanes, start_min, duration_min}]
    initial_orientation: 0    # every camera's orientation at start
    render_cameras: ""        # cameras rendered to /ttcx/camera_<id>/image: "1,3", "all"; "" = none
    render_fps: 5.0           # rendered frames per simulated second [Hz]
    render_width: 320         # rendered frame size [px]
    render_height: 180
    ideal_for_rendered: false # also publish a rendered camera's ideal observation
    snapshot_every: 30        # lockstep: steps between snapshots of the twin; 0 = off
    snapshot_dir: ""          # snapshots + tilt journal (the graph: ${run_dir}/bridge_state)
    output_dir: ""            # a .sumocfg's own outputs go here (the graph: ${run_dir}/sumo)
