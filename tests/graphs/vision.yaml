# Test graph: camera 1 seen through rendered frames and its detector node (the other five by the
# ideal detector), persistence predictor, round-robin controllers, lockstep.
name: vision
args:
  begin_min: 480.0
  end_min: 484.0
cameras: ["1", "2", "3", "4", "5", "6"]
nodes:
  - name: sumo_bridge
    package: ttcx_sim_bridge
    executable: sumo_bridge
    params: [ttcx_sim_bridge/sumo_bridge.yaml]
    parameters: {begin_min: "${begin_min}", end_min: "${end_min}", render_cameras: "1",
                 render_fps: 5.0, min_truth_subscribers: 1, lockstep_timeout_s: 20.0}
    required: true
  - name: detector_1
    package: ttcx_detector
    executable: detector_node
    params: [ttcx_detector/detector.yaml]
    parameters: {camera_id: "1", image_topic: /ttcx/camera_1/image, presets_from_twin: true,
                 fps: 5.0, origin_min: "${begin_min}", interval_s: 60.0, use_sim_time: true}
  - name: predictor
    package: ttcx_predictor
    executable: predictor_node
    params: [ttcx_predictor/predictor.yaml]
    parameters: {use_sim_time: true, step_timeout_s: 20.0}
  - name: monitor
    package: ttcx_sim_bridge
    executable: monitor
    parameters: {output_dir: "${run_dir}", use_sim_time: true}
  - name: controller_${camera}
    per_camera: true
    package: ttcx_controller
    executable: controller_node
    params: [ttcx_controller/controller.yaml]
    parameters: {camera_id: "${camera}", policy: round_robin, use_sim_time: true}
