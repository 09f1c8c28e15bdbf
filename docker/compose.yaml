# TTC-X as separate containers on one DDS domain: the SUMO bridge, the predictor, the monitor and
# one controller per camera (the Flatbush graph, graphs/flatbush.yaml, split into one container
# per node), plus an optional recorder.
#
#   docker compose -f docker/compose.yaml up --build          # the graph, a simulated day
#   docker compose -f docker/compose.yaml --profile record up # ... and record it into runs/
#   SEED=3 BEGIN_MIN=420.0 END_MIN=600.0 docker compose -f docker/compose.yaml up
#
# Each container runs the script launcher on one node of the graph (`--only NAME`), so the
# parameters are exactly the graph's; the run folder of every node is under ./runs/compose/
# (the monitor's summary.json / trace.npz, the controllers' policy files, the logs).
# DDS: one domain (ROS_DOMAIN_ID), discovery on the compose network's subnet, UDP only
# (Fast DDS would otherwise try shared memory between containers that do not share /dev/shm).
#
# Not checked here: these machines have no Docker engine, so this file has never been run
# (docs/operations.md, "Docker").

x-ttcx: &ttcx
  image: ttcx
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    ROS_DOMAIN_ID: "${ROS_DOMAIN_ID:-42}"
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4
  volumes:
    - ../runs:/ttcx/runs
  networks: [ttcx]
  init: true                 # SIGTERM from `docker compose down` reaches the launcher
  stop_grace_period: 15s


services:
  sumo_bridge:
    <<: *ttcx
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only sumo_bridge ${ARGS:-} --arg seed=${SEED:-0} --arg begin_min=${BEGIN_MIN:-0.0} --arg end_min=${END_MIN:-1440.0} --log-dir runs/compose/sumo_bridge"]
  predictor:
    <<: *ttcx
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only predictor ${ARGS:-} --log-dir runs/compose/predictor"]
  monitor:
    <<: *ttcx
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only monitor ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/monitor"]
  controller_1: &controller
    <<: *ttcx
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_1 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_1"]
  controller_2:
    <<: *controller
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_2 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_2"]
  controller_3:
    <<: *controller
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_3 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_3"]
  controller_4:
    <<: *controller
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_4 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_4"]
  controller_5:
    <<: *controller
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_5 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_5"]
  controller_6:
    <<: *controller
    command: ["bash", "-c", "./ttcx launch graphs/flatbush.yaml --only controller_6 ${ARGS:-} --arg seed=${SEED:-0} --log-dir runs/compose/controller_6"]
  recorder:                  # only with --profile record; the bag lands in runs/compose/bags/
    <<: *ttcx
    profiles: [record]
    command: ["bash", "-c", "exec ./ttcx run python -m ttcx_record.cli record -o runs/compose/bags/ttcx-$$(date +%Y%m%d-%H%M%S)"]

networks:
  ttcx: {}
