#!/bin/sh
# Docker HEALTHCHECK of the AnytimeFusion image: healthy while the service's liveliness token
# <root>/alive/<service>/* is on the bus. The service is AF_SERVICE if set, else the
# `python -m services.<name>` process found in the container (with or without an init process).
set -eu
svc=${AF_SERVICE:-}
if [ -z "$svc" ]; then
  for f in /proc/[0-9]*/cmdline; do
    args=$(tr '\000' ' ' <"$f" 2>/dev/null) || continue
    case "$args" in
      *"-m services."*)
        svc=${args#*-m services.}
        svc=${svc%% *}
        break
        ;;
    esac
  done
fi
if [ -z "$svc" ]; then
  echo "af-healthcheck: no 'python -m services.<name>' process in this container" >&2
  exit 1
fi
exec anytimefusion health "$svc" --connect "${AF_CONNECT:-tcp/127.0.0.1:7447}"
