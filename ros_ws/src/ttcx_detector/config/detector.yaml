/**:
  ros__parameters:
    source: ""              # video file or stream URL; "" subscribes to image_topic
    image_topic: image_raw  # sensor_msgs/Image topic when source is ""
    image_reliable: false   # true: reliable, 400 deep (nothing lost); false: sensor-data QoS
    fps: 30.0               # frames read per second from a file/stream [Hz]
    video_fps: 0.0          # the video's own time base [Hz]; 0.0 = the file's frame rate
    presets_file: ""        # YAML presets (orientation -> view, link bands, calibration); "" =
                            #   frame checks and diagnostics only, no counting
    orientation: 0          # orientation counted until a CameraState says otherwise
    origin_min: 0.0         # start of interval 0, minute of day (the bridge's begin_min)
    interval_s: 60.0        # one CameraObservation per interval of video time [s]
    presets_from_twin: false  # count the twin's rendered frames (presets from /ttcx/network)
    render_width: 320       # presets_from_twin: rendered frame size [px]
    render_height: 180
    backend: mog2           # mog2 (no weights) | yolo (needs weights)
    weights: ""             # yolo: a local .onnx (OpenCV DNN) or .pt (ultralytics) file; never
                            #   downloaded
    debug_image: false      # publish annotated frames on /ttcx/camera_<id>/debug_image
    learn_s: 1.0            # mog2: video seconds that re-learn the background after a slew [s]
