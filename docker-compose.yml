# The whole service on one machine: an MQTT broker, a simulated fleet and swarmd flying the
# default mission (missions/attack.json, 25 UAVs), outputs kept in the `swarmd-out` volume.
#
#   cp .env.example .env       # then set the two MQTT passwords and the signing passphrase
#   docker compose up          # builds the image from the Dockerfile on first use
#
# Every setting comes from the environment or .env, each one listed with its default in
# .env.example. From the host:
# - QGroundControl: swarmd forwards every vehicle's traffic to UDP 14550 of the host, where
#   QGroundControl listens by default (GCS_HOST, GCS_PORT), and routes its commands back. Or
#   add a UDP link in QGroundControl to 127.0.0.1:14540, swarmd's port published to the host.
#   Every frame is signed (MAVLINK_SIGNING_PASSPHRASE): a ground station's frames count only
#   if signed with the same key, so only a station holding it is learned (--learn-gcs) or
#   commands a vehicle.
# - The swarm console: http://127.0.0.1:8080/ in a browser, user `operator` (commands and
#   uploads) or `viewer` (watches), passwords CONSOLE_OPERATOR_PASSWORD, CONSOLE_VIEWER_PASSWORD.
# - MQTT: the broker on 127.0.0.1:1883, e.g.
#   mosquitto_sub -h 127.0.0.1 -u operator -P "$MQTT_OPERATOR_PASSWORD" -t 'swarmd/#' -v
# - Missions: swarmd flies the default mission, then every mission uploaded over MQTT, one
#   after another (`swarmd run --serve`), e.g. from the host with the operator's login:
#   swarmd upload missions/fig10-formation.json --mqtt mqtt://127.0.0.1:1883 \
#     --mqtt-username operator --swarm-id swarm1   # password from $SWARMD_MQTT_PASSWORD
# `docker compose down` stops swarmd first (it depends on the fleet, and compose stops services
# in reverse dependency order): on SIGTERM it holds every vehicle in the air and writes its
# outputs, then the fleet stops. Each mission's outputs are in the volume, one folder per
# mission id:
#   docker compose run --rm --no-deps --entrypoint ls swarmd -lR /data/swarm1
#
# tests/unit/test_compose.py checks this file against the Compose Specification and the
# commands against the real command lines; tests/integration/test_compose_services.py runs the
# same commands as local processes with a real mosquitto.

services:
  mosquitto:
    image: eclipse-mosquitto:2
    # Writes the password file from the environment, then runs mosquitto (deploy/mosquitto/).
    entrypoint: ["/bin/sh", "/mosquitto/config/entrypoint.sh"]
    command: ["mosquitto", "-c", "/mosquitto/config/mosquitto.conf"]
    environment:
      MQTT_SWARMD_PASSWORD: ${MQTT_SWARMD_PASSWORD:?set MQTT_SWARMD_PASSWORD (see .env.example)}
      MQTT_OPERATOR_PASSWORD: ${MQTT_OPERATOR_PASSWORD:?set MQTT_OPERATOR_PASSWORD (see .env.example)}
    volumes:
      - ./deploy/mosquitto:/mosquitto/config:ro
      - mosquitto-data:/mosquitto/data
    ports:
      - "${MQTT_BIND_ADDRESS:-127.0.0.1}:${MQTT_HOST_PORT:-1883}:1883/tcp"
    healthcheck:
      # Healthy once the broker takes a login and a subscription (-E: exit on the SUBACK).
      test: ["CMD-SHELL", "mosquitto_sub -h 127.0.0.1 -p 1883 -u swarmd -P \"$$MQTT_SWARMD_PASSWORD\" -t swarmd/healthcheck -E"]
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 10s
    restart: unless-stopped

  swarmd:
    # The one image of both project services, built here once; the fleet runs it too.
    build: .
    image: ${SWARMD_IMAGE:-swarmd:local}
    command:
      - run
      - --mission
      - /app/missions/${SWARMD_MISSION:-attack.json}
      - --listen
      - udp:0.0.0.0:14540
      - --gcs
      - udp:${GCS_HOST:-host.docker.internal}:${GCS_PORT:-14550}
      # Ground stations that send their (signed) heartbeat to swarmd's port, at most 4.
      - --learn-gcs
      - --mqtt
      - mqtt://mosquitto:1883
      - --mqtt-username
      - swarmd
      - --swarm-id
      - ${SWARMD_SWARM_ID:-swarm1}
      - --time-scale
      - ${SWARMD_TIME_SCALE:-1}
      # Mission seconds to wait for the fleet, which starts once swarmd listens: generous,
      # as discovery ends the moment the mission's count of vehicles is heard.
      - --discovery-timeout
      - ${SWARMD_DISCOVERY_TIMEOUT:-600}
      - --out
      - /data/${SWARMD_SWARM_ID:-swarm1}
      - --serve
      # The swarm console (a browser page), published on the host's loopback below.
      - --web
      - 0.0.0.0:8080
    environment:
      SWARMD_MQTT_PASSWORD: ${MQTT_SWARMD_PASSWORD:?set MQTT_SWARMD_PASSWORD (see .env.example)}
      # MAVLink 2 signing, always on here: without it anyone who reaches UDP 14540 commands
      # the fleet through swarmd. The fleet signs with the same key.
      SWARMD_SIGNING_PASSPHRASE: ${MAVLINK_SIGNING_PASSPHRASE:?set MAVLINK_SIGNING_PASSPHRASE (see .env.example)}
      # The console's two users: the operator commands and uploads, the viewer watches.
      SWARMD_WEB_OPERATOR: operator:${CONSOLE_OPERATOR_PASSWORD:?set CONSOLE_OPERATOR_PASSWORD (see .env.example)}
      SWARMD_WEB_VIEWER: viewer:${CONSOLE_VIEWER_PASSWORD:?set CONSOLE_VIEWER_PASSWORD (see .env.example)}
    extra_hosts:
      # The host, where QGroundControl listens (Docker Desktop knows the name; Linux needs this).
      - host.docker.internal:host-gateway
    expose:
      - 14540/udp
      - 8080/tcp
    ports:
      # A ground station on the host may also connect to swarmd's own port (signed).
      - "${MAVLINK_BIND_ADDRESS:-127.0.0.1}:${MAVLINK_HOST_PORT:-14540}:14540/udp"
      # The console: http://127.0.0.1:8080/ on the host, loopback only by default.
      - "${CONSOLE_BIND_ADDRESS:-127.0.0.1}:${CONSOLE_HOST_PORT:-8080}:8080/tcp"
    volumes:
      - swarmd-out:/data
    depends_on:
      mosquitto:
        condition: service_healthy
      # Started after the fleet, so stopped before it: the hold on SIGTERM holds a live fleet.
      fleet:
        condition: service_started
    healthcheck:
      # Healthy once swarmd listens for the vehicles: 0.0.0.0:14540 (38CC in hex) is bound.
      test: ["CMD", "grep", "-q", " 00000000:38CC ", "/proc/net/udp"]
      interval: 5s
      timeout: 3s
      retries: 6
      start_period: 5s
    # SIGTERM holds every vehicle in the air (its acks waited for) and writes the outputs and
    # figures before swarmd exits: a minute, for a loaded 2-core machine.
    stop_grace_period: 60s

  fleet:
    # swarmd's image, never pulled: `docker compose up` builds it for the swarmd service.
    image: ${SWARMD_IMAGE:-swarmd:local}
    pull_policy: never
    entrypoint: ["sim-autopilot"]
    # The vehicles speak to swarmd only; swarmd forwards them to the ground station. For a
    # direct link as well, add: --gcs udp:host.docker.internal:14550 (and the extra_hosts line).
    command:
      - --mission
      - /app/missions/${SWARMD_MISSION:-attack.json}
      - --connect
      - udp:swarmd:14540
      # The fleet starts first: swarmd's name resolves once its container runs.
      - --connect-wait
      - "120"
      - --time-scale
      - ${SWARMD_TIME_SCALE:-1}
    environment:
      SIM_AUTOPILOT_SIGNING_PASSPHRASE: ${MAVLINK_SIGNING_PASSPHRASE:?set MAVLINK_SIGNING_PASSPHRASE (see .env.example)}

volumes:
  mosquitto-data:
  swarmd-out:
