# Shore side of a fleet: one router that joins the routers of several vessels. Run it on the
# shore host on its own (paths are relative to this file):
#   docker compose -f deploy/compose/shore.yml up -d
# Edit deploy/zenoh/shore-router.json5 (connect/endpoints: each vessel's router, which that
# vessel publishes with AF_ROUTER_PUBLISH=0.0.0.0:7447). Then any app on shore subscribes to
# anytimefusion/*/tracks through tcp/<shore-host>:7447, e.g.
#   anytimefusion tracks --connect tcp/<shore-host>:7447
name: anytimefusion-shore

services:
  shore-router:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/shore-router.json5"]
    restart: unless-stopped
    init: true
    env_file:
      - ../env/router.env
    volumes:
      - ../zenoh/shore-router.json5:/etc/zenoh/shore-router.json5:ro
    ports:
      - "${AF_SHORE_PUBLISH:-7447}:7447/tcp"
