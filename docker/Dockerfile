# rollover: ROS 2 Jazzy (PyPI wheels) + numerical core, in one image.
#
# Build from the repository root (the context must be the repo, not docker/):
#   docker build -f docker/Dockerfile -t rollover .
# Run the nodes with docker/compose.yaml:
#   docker compose -f docker/compose.yaml up
#
# The ROS 2 Jazzy core comes from PyPI wheels (ros-jazzy-*, cp311, manylinux_2_28), so a plain
# Debian bookworm Python 3.11 image is enough: no ROS apt repository, no /opt/ros.
FROM python:3.11-slim-bookworm

# build-essential + cmake: to build msgs/ (rosidl C/C++ typesupport); git: for pip VCS pins
RUN apt-get update \
 && apt-get install -y --no-install-recommends build-essential cmake git \
 && rm -rf /var/lib/apt/lists/*

ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PYTHON=python3.11 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

WORKDIR /opt/rollover

# 1) dependencies and interfaces first, so this (slow) layer is cached across code changes
COPY requirements.txt requirements-lock.txt ./
COPY scripts/ scripts/
COPY msgs/ msgs/
RUN bash scripts/setup.sh

# 2) the project itself; setup.sh skips what step 1 did and runs `pip install -e .`
COPY . .
RUN bash scripts/setup.sh \
 && .venv/bin/python -c "from rollover_interfaces.srv import FindGait; from rollover_interfaces.action import RunSweep"

ENV PATH=/opt/rollover/.venv/bin:$PATH
CMD ["/opt/rollover/.venv/bin/python", "-c", "import rollover_interfaces.msg; print('rollover image: pick a service from docker/compose.yaml')"]
