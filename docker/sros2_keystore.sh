#!/usr/bin/env bash
# Make the SROS2 keystore of a TTC-X graph: one enclave per node, /ttcx/<node name> (the launcher
# runs every node in that enclave when ROS_SECURITY_ENABLE=true). Needs a full ROS install with
# sros2 (docker/Dockerfile.ros); the PyPI wheels have neither sros2 nor DDS-Security.
#
#   docker run --rm -v "$PWD/keystore:/keystore" ttcx-ros docker/sros2_keystore.sh /keystore
#   docker/sros2_keystore.sh KEYSTORE [GRAPH] [launcher options, e.g. --num-cameras 3]
#
# The enclaves get sros2's default permissions (every topic and service of the domain). For
# least privilege, write a policy (sros2 policy XML: the topics each node publishes and
# subscribes, see docs/architecture.md, "The graph") and use `ros2 security create_permission` per enclave.
set -euo pipefail
KS=${1:?usage: sros2_keystore.sh KEYSTORE [GRAPH] [launcher options]}
GRAPH=${2:-graphs/flatbush.yaml}
shift $(( $# >= 2 ? 2 : 1 ))
cd "$(dirname "${BASH_SOURCE[0]}")/.."
[ -d "$KS/enclaves" ] || ros2 security create_keystore "$KS"
# the node names the launcher would start (its dry run prints one command per node)
names=$(ROS_SECURITY_ENABLE=false python3 scripts/ttcx_launch.py "$GRAPH" --dry-run "$@" \
        --log-dir /tmp/ttcx-keystore-dry-run | sed -n 's/.*__node:=\([A-Za-z0-9_]*\).*/\1/p')
for n in $names; do
  if [ -d "$KS/enclaves/ttcx/$n" ]; then echo "enclave /ttcx/$n exists"; continue; fi
  ros2 security create_enclave "$KS" "/ttcx/$n"
done
echo "keystore $KS: enclaves for $(echo "$names" | wc -w) nodes; run with"
echo "  ROS_SECURITY_KEYSTORE=$KS ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce"
