#!/bin/sh
# Entrypoint of the AnytimeFusion image.
#   <service> [args...]   runs `python -m services.<service>` (store, ingest, calibration, ipm,
#                         fusion, nmea, viewer: whatever services/<name>/__main__.py exists)
#   --help                lists the services in the image
#   anything else         is run as a command (e.g. `anytimefusion tracks --connect ...`)
set -eu

services() {
  python - <<'PY'
import pkgutil, services
print(" ".join(sorted(m.name for m in pkgutil.iter_modules(services.__path__) if m.ispkg)))
PY
}

name=${1:---help}
case "$name" in
  --help | -h | help)
    echo "usage: docker run IMAGE SERVICE [ARGS...] | COMMAND [ARGS...]"
    echo "services: $(services)"
    exit 0
    ;;
  *[!a-z0-9_]*)
    exec "$@"
    ;;
esac
if python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("services." + sys.argv[1] + ".__main__") is None)' "$name" 2>/dev/null; then
  shift
  exec python -m "services.$name" "$@"
fi
exec "$@"
