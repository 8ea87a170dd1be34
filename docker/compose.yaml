# rollover nodes, one service each:  docker compose -f docker/compose.yaml up --build
#
# Networking: every node runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, i.e. Fast DDS only
# discovers peers on 127.0.0.1 and sends no multicast. Each container on a bridge network has
# its own loopback, so nodes in different containers would never find each other; with
# network_mode: host all containers share the host's loopback and find each other there, while
# discovery still stays on localhost (nothing is sent to other machines).
# ipc: host: Fast DDS uses its shared-memory transport between participants it sees on the
# same host; containers with private /dev/shm would then fail to exchange data, so they share
# the host's IPC namespace (and /dev/shm) too.

x-rollover: &rollover
  image: rollover:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  ipc: host
  init: true            # forward SIGTERM to the node (it exits cleanly on ExternalShutdownException)
  restart: "no"
  working_dir: /opt/rollover
  environment:
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    PYTHONUNBUFFERED: "1"
  volumes:
    - ../out:/opt/rollover/out      # bags and sweep results

services:
  gait_server:
    <<: *rollover
    command: [".venv/bin/rollover-gait-server"]

  sweep_manager:
    <<: *rollover
    command: [".venv/bin/rollover-sweep-manager"]
    depends_on: [gait_server]

  sim:
    <<: *rollover
    command: [".venv/bin/rollover-sim"]
