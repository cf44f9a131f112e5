# Secure variant: mutual TLS, user/password and the access-control list of
# deploy/zenoh/router-secure.json5. Paths are relative to the repository root (the directory
# of the first compose file):
#   deploy/zenoh/tls/make-test-ca.sh          # test CA, certificates, users.txt, clients/*.json5
#   docker compose -f docker-compose.yml -f deploy/compose/secure.yml up -d
# Each service gets its own client config (its certificate, user and password) and connects
# over TLS; the router accepts nothing else.
services:
  router:
    command: ["-c", "/etc/zenoh/router-secure.json5"]
    volumes:
      - ./deploy/zenoh/router-secure.json5:/etc/zenoh/router-secure.json5:ro
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  store:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/store.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  ingest:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/ingest.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  calibration:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/calibration.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  calibration-next:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/calibration.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  ipm:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/ipm.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  fusion:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/fusion.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  nmea:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/nmea.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro

  viewer:
    environment:
      AF_CONNECT: tls/router:7447
      AF_ZENOH_CONFIG: /etc/anytimefusion/secrets/clients/viewer.json5
    volumes:
      - ./deploy/zenoh/tls/out:/etc/anytimefusion/secrets:ro
