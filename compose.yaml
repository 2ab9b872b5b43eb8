# mecanav on real hardware:
#   once:           mecanav certs certs --machines pi laptop   (copy certs/ to both)
#   on the Pi:      docker compose --profile pi up
#   on the laptop:  docker compose --profile laptop up
# Each machine runs a Zenoh router; its services are clients of it, and the
# Pi's router connects to the laptop's over mutual TLS: on the Pi put the
# laptop's address in `.env` (MECANAV_LAPTOP_ROUTER=tls/192.168.1.20:7448);
# the default joins a laptop profile running on the same machine. Move a
# heavy service to the Pi by changing its `profiles`, nothing else.
#
# Security (README "Security"): the routers enforce config/robot.toml's
# [zenoh.access]. Local services reach their router over plain TCP on
# loopback only; the machines meet over TLS, each showing its certificate
# from ${MECANAV_CERTS:-./certs}. Only containers that hold the laptop's key
# (its router, planner and console) may command the robot.
#
# Without hardware, on one machine:
#   docker compose --profile sim up
# runs the simulator with the Pi side (one container: the drivers read the
# simulated devices' pseudo-terminals) and the laptop side against it, in sim
# time; the console is on http://localhost:8080. MECANAV_SIM_WORLD picks the
# world (default lab).
#
# Every container is healthy while its service holds its liveliness token
# (`mecanav ls --check SERVICE`).

x-service: &service
  restart: unless-stopped
  network_mode: host   # Zenoh scouting and low latency on the robot's LAN
  volumes:
    - ./config/robot.toml:/etc/mecanav/robot.toml:ro
  environment:
    MECANAV_CONFIG: /etc/mecanav/robot.toml
    MECANAV_ROBOT: ${MECANAV_ROBOT:-robot}

# A machine's TLS identity, mounted only where it is needed.
x-pi-certs: &pi-certs
  - ./config/robot.toml:/etc/mecanav/robot.toml:ro
  - ${MECANAV_CERTS:-./certs}/ca.pem:/etc/mecanav/certs/ca.pem:ro
  - ${MECANAV_CERTS:-./certs}/pi.pem:/etc/mecanav/certs/machine.pem:ro
  - ${MECANAV_CERTS:-./certs}/pi.key:/etc/mecanav/certs/machine.key:ro

x-laptop-certs: &laptop-certs
  - ./config/robot.toml:/etc/mecanav/robot.toml:ro
  - ${MECANAV_CERTS:-./certs}/ca.pem:/etc/mecanav/certs/ca.pem:ro
  - ${MECANAV_CERTS:-./certs}/laptop.pem:/etc/mecanav/certs/machine.pem:ro
  - ${MECANAV_CERTS:-./certs}/laptop.key:/etc/mecanav/certs/machine.key:ro

x-pi: &pi
  <<: *service
  image: mecanav:pi
  build:
    context: .
    target: app
    args:
      EXTRAS: pi

x-laptop: &laptop
  <<: *service
  image: mecanav:laptop
  build:
    context: .
    target: app
    args:
      EXTRAS: all

x-health: &health
  interval: 15s
  timeout: 10s
  start_period: 30s
  retries: 3

x-sim: &sim
  <<: *service
  image: mecanav:sim
  build:
    context: .
    target: sim
    args:
      EXTRAS: all
  volumes:
    - ./config/sim.toml:/etc/mecanav/robot.toml:ro

services:
  router-pi:
    <<: *pi
    profiles: [pi]
    volumes: *pi-certs
    command: ["router", "--listen", "tcp/127.0.0.1:7447",
              "--connect", "${MECANAV_LAPTOP_ROUTER:-tls/127.0.0.1:7448}"]

  base_driver:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    devices:
      - ${MECANAV_BASE_PORT:-/dev/ttyACM0}:/dev/ttyACM0
    command: ["run", "base_driver", "--mode", "client",
              "--connect", "tcp/127.0.0.1:7447"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "base_driver", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7447"]

  lidar:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    devices:
      - ${MECANAV_LIDAR_PORT:-/dev/ttyUSB0}:/dev/ttyUSB0
    command: ["run", "lidar", "--mode", "client", "--connect", "tcp/127.0.0.1:7447"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "lidar", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7447"]

  imu_bridge:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    command: ["run", "imu_bridge", "--mode", "client",
              "--connect", "tcp/127.0.0.1:7447"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "imu_bridge", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7447"]

  fusion:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    command: ["run", "fusion", "--mode", "client", "--connect", "tcp/127.0.0.1:7447"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "fusion", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7447"]

  router-laptop:
    <<: *laptop
    profiles: [laptop]
    volumes: *laptop-certs
    command: ["router", "--listen", "tls/0.0.0.0:7448",
              "--listen", "tcp/127.0.0.1:7449"]

  slam:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes:
      - ./config/robot.toml:/etc/mecanav/robot.toml:ro
      - ./maps:/home/mecanav/maps
    command: ["run", "slam", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "slam", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]

  amcl:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes:
      - ./config/robot.toml:/etc/mecanav/robot.toml:ro
      - ./maps:/home/mecanav/maps:ro
    command: ["run", "amcl", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "amcl", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]

  planner:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes: *laptop-certs
    command: ["run", "planner", "--mode", "client", "--connect", "tls/127.0.0.1:7448"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "planner", "--mode", "client",
             "--connect", "tls/127.0.0.1:7448"]

  console:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes: *laptop-certs
    command: ["run", "console", "--mode", "client", "--connect", "tls/127.0.0.1:7448"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "console", "--mode", "client",
             "--connect", "tls/127.0.0.1:7448"]

  # --- sim profile: one machine, no hardware --------------------------------
  # `mecanav up --sim` runs the router (7449), the simulator and the Pi side in
  # one container, so the drivers can open the simulator's pseudo-terminals.
  sim:
    <<: *sim
    profiles: [sim]
    command: ["up", "--sim", "--config", "/etc/mecanav/robot.toml",
              "--endpoint", "tcp/127.0.0.1:7449",
              "--world", "${MECANAV_SIM_WORLD:-lab}"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "sim", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]

  slam-sim:
    <<: *sim
    profiles: [sim]
    depends_on: [sim]
    volumes:
      - ./config/sim.toml:/etc/mecanav/robot.toml:ro
      - ./maps:/home/mecanav/maps
    command: ["run", "slam", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "slam", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]

  planner-sim:
    <<: *sim
    profiles: [sim]
    depends_on: [sim]
    command: ["run", "planner", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "planner", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]

  console-sim:
    <<: *sim
    profiles: [sim]
    depends_on: [sim]
    command: ["run", "console", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]
    healthcheck:
      <<: *health
      test: ["CMD", "mecanav", "ls", "--check", "console", "--mode", "client",
             "--connect", "tcp/127.0.0.1:7449"]
