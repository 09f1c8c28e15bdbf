# Secured variant of docker/compose.yaml (override file): every container on the full-ROS image
# (docker/Dockerfile.ros, Fast DDS with DDS-Security), the keystore of docker/sros2_keystore.sh
# mounted read-only, Enforce: a participant without a valid enclave is not let in.
#
#   docker build -f docker/Dockerfile.ros -t ttcx-ros .
#   docker run --rm -v "$PWD/keystore:/keystore" ttcx-ros docker/sros2_keystore.sh /keystore
#   docker compose -f docker/compose.yaml -f docker/compose.secure.yaml up
#
# Not checked here: no Docker engine, no apt ROS on these machines (docs/operations.md, "Security").
x-secure: &secure
  image: ttcx-ros
  build:
    context: ..
    dockerfile: docker/Dockerfile.ros
  environment:
    ROS_SECURITY_ENABLE: "true"
    ROS_SECURITY_STRATEGY: Enforce
    ROS_SECURITY_KEYSTORE: /keystore
  volumes:
    - ../runs:/ttcx/runs
    - ../keystore:/keystore:ro

services:
  sumo_bridge: *secure
  predictor: *secure
  monitor: *secure
  controller_1: *secure
  controller_2: *secure
  controller_3: *secure
  controller_4: *secure
  controller_5: *secure
  controller_6: *secure
  recorder: *secure
