# AnytimeFusion onboard: one Zenoh router and the services as its clients.
#   docker compose build                     # the image, from deploy/Dockerfile
#   docker compose up -d                     # replay ./data/recording (AF_RECORDING_DIR)
#   AF_INGEST_SOURCE=live docker compose up -d
#   docker compose --profile hotswap up -d calibration-next   # see docs/deploy.md
# Settings: deploy/env/*.env (inside the containers) and deploy/env/compose.env (this file's
# ${...} variables). Secure variant: -f docker-compose.yml -f deploy/compose/secure.yml.
name: anytimefusion

x-service: &service
  image: ${AF_IMAGE:-anytimefusion:0.1.0}
  # Every service runs the same image; `docker compose build` builds it once from here.
  build:
    context: .
    dockerfile: deploy/Dockerfile
  restart: unless-stopped
  init: true
  read_only: true
  tmpfs:
    - /tmp
  cap_drop:
    - ALL
  security_opt:
    - no-new-privileges:true
  stop_grace_period: 5s
  depends_on:
    router:
      condition: service_started

services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    restart: unless-stopped
    init: true
    env_file:
      - deploy/env/router.env
    volumes:
      - ./deploy/zenoh/router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "${AF_ROUTER_PUBLISH:-127.0.0.1:7447}:7447/tcp"

  store:
    <<: *service
    command: ["store"]
    env_file:
      - deploy/env/common.env
      - deploy/env/store.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
      - store-data:/data
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health store --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  ingest:
    <<: *service
    command: ["ingest"]
    env_file:
      - deploy/env/common.env
      - deploy/env/ingest.env
    environment:
      # recording | live | simulator: one of deploy/ingest/*.yaml
      AF_INGEST_SETTINGS_FILE: /etc/anytimefusion/ingest/${AF_INGEST_SOURCE:-recording}.yaml
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
      - ./deploy/ingest:/etc/anytimefusion/ingest:ro
      - ${AF_RECORDING_DIR:-./data/recording}:/recording:ro
    ports:
      - "${AF_INGEST_NMEA_PORT:-10110}:10110/udp"
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health ingest --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  calibration:
    <<: *service
    command: ["calibration"]
    env_file:
      - deploy/env/common.env
      - deploy/env/calibration.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health calibration --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  # A second calibration variant for hot swap: starts as a standby and takes over when the
  # active instance's liveliness token goes away (docs/deploy.md, "Hot swap").
  calibration-next:
    <<: *service
    image: ${AF_CALIBRATION_NEXT_IMAGE:-anytimefusion:next}
    profiles: ["hotswap"]
    command: ["calibration"]
    env_file:
      - deploy/env/common.env
      - deploy/env/calibration.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health calibration --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  ipm:
    <<: *service
    command: ["ipm"]
    env_file:
      - deploy/env/common.env
      - deploy/env/ipm.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health ipm --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  fusion:
    <<: *service
    command: ["fusion"]
    env_file:
      - deploy/env/common.env
      - deploy/env/fusion.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health fusion --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  nmea:
    <<: *service
    command: ["nmea"]
    env_file:
      - deploy/env/common.env
      - deploy/env/nmea.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    extra_hosts:
      - "host.docker.internal:host-gateway"
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health nmea --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

  viewer:
    <<: *service
    command: ["viewer"]
    env_file:
      - deploy/env/common.env
      - deploy/env/viewer.env
    volumes:
      - ./deploy/zenoh/client.json5:/etc/anytimefusion/zenoh/client.json5:ro
    ports:
      - "${AF_VIEWER_PUBLISH:-127.0.0.1:8080}:8080/tcp"
    healthcheck:
      test: ["CMD-SHELL", "anytimefusion health viewer --connect \"$${AF_CONNECT}\""]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3

volumes:
  store-data:
