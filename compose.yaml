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
    args:
      EXTRAS: pi

x-laptop: &laptop
  <<: *service
  image: mecanav:laptop
  build:
    context: .
    args:
      EXTRAS: all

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

  lidar:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    devices:
      - ${MECANAV_LIDAR_PORT:-/dev/ttyUSB0}:/dev/ttyUSB0
    command: ["run", "lidar", "--mode", "client", "--connect", "tcp/127.0.0.1:7447"]

  imu_bridge:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    command: ["run", "imu_bridge", "--mode", "client",
              "--connect", "tcp/127.0.0.1:7447"]

  fusion:
    <<: *pi
    profiles: [pi]
    depends_on: [router-pi]
    command: ["run", "fusion", "--mode", "client", "--connect", "tcp/127.0.0.1:7447"]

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

  amcl:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes:
      - ./config/robot.toml:/etc/mecanav/robot.toml:ro
      - ./maps:/home/mecanav/maps:ro
    command: ["run", "amcl", "--mode", "client", "--connect", "tcp/127.0.0.1:7449"]

  planner:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes: *laptop-certs
    command: ["run", "planner", "--mode", "client", "--connect", "tls/127.0.0.1:7448"]

  console:
    <<: *laptop
    profiles: [laptop]
    depends_on: [router-laptop]
    volumes: *laptop-certs
    command: ["run", "console", "--mode", "client", "--connect", "tls/127.0.0.1:7448"]
