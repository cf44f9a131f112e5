# Ingest source "recording" (the default): replay the recording that docker-compose.yml mounts
# read-only at /recording (host directory AF_RECORDING_DIR), at its recorded pace.
recording: /recording
speed: "1"  # a factor, or "max"
loop: false
# Stay up (and healthy) after the last frame; `restart: unless-stopped` would replay it again.
exit_when_done: false
