# TTC-X image: the same workspace, built by the same set-up script as on a bare machine.
#   docker build -f docker/Dockerfile -t ttcx .
#   docker run --rm -it ttcx                      # the demo graph (./ttcx demo)
#   docker run --rm -it ttcx ./ttcx test          # the test suite
# Not built here: these machines have no Docker engine (see README, "Docker").
FROM python:3.11-slim-bookworm

# cmake/make/g++ build ttcx_msgs (rosidl); git for the test helpers; procps for ps/kill in tests
RUN apt-get update \
 && apt-get install -y --no-install-recommends cmake make g++ git procps \
 && rm -rf /var/lib/apt/lists/*

# torch==2.13.0+cpu (requirements/constraints.txt) comes from PyTorch's CPU wheel index; PyPI
# alone only has the multi-GB CUDA build of that version.
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ENV PIP_EXTRA_INDEX_URL=${TORCH_INDEX_URL} \
    PIP_NO_CACHE_DIR=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

WORKDIR /ttcx
# dependencies first, so a source change does not reinstall the venv
COPY requirements/ requirements/
COPY scripts/ scripts/
COPY ros_ws/src/ ros_ws/src/
COPY ttcx pytest.ini ./
RUN bash scripts/setup.sh
COPY . .
RUN bash scripts/setup.sh

CMD ["./ttcx", "demo"]
