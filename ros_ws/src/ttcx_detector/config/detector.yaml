/**:
  ros__parameters:
    source: ""              # video file or stream URL; "" subscribes to image_topic
    image_topic: image_raw  # sensor_msgs/Image topic when source is ""
    fps: 30.0               # frames read per second from a file/stream [Hz]
