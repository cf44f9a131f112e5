# syntax=docker/dockerfile:1
# One image for every AnytimeFusion service:
#   docker build -f deploy/Dockerfile -t anytimefusion:0.1.0 .
#   docker run anytimefusion:0.1.0 fusion      # = python -m services.fusion
#   docker run anytimefusion:0.1.0 anytimefusion --help
ARG PYTHON_IMAGE=python:3.11.14-slim-bookworm

# ---- build: locked dependencies, then the package itself, into a virtual environment
FROM ${PYTHON_IMAGE} AS build
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
# The lock first: this layer is rebuilt only when the lock changes. Wheels only.
COPY requirements.lock ./
RUN pip install --no-cache-dir --only-binary=:all: -r requirements.lock
COPY pyproject.toml README.md ./
COPY common ./common
COPY services ./services
# --no-deps: everything the package needs came from the lock above; nothing floats in here.
RUN pip install --no-cache-dir --no-deps . \
    && pip check

# ---- runtime: the virtual environment and two small scripts, run as an unprivileged user
FROM ${PYTHON_IMAGE} AS runtime
LABEL org.opencontainers.image.title="anytimefusion" \
      org.opencontainers.image.description="Camera-radar sensor fusion for ships, as Zenoh services" \
      org.opencontainers.image.version="0.1.0"
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    MPLCONFIGDIR=/tmp/matplotlib \
    AF_CONNECT=tcp/router:7447 \
    AF_LOG_FORMAT=json
RUN groupadd --system --gid 10001 af \
    && useradd --system --uid 10001 --gid af --home-dir /home/af --create-home \
       --shell /usr/sbin/nologin af \
    && mkdir -p /data \
    && chown af:af /data
COPY --from=build /opt/venv /opt/venv
COPY --chmod=0755 deploy/docker-entrypoint.sh /usr/local/bin/docker-entrypoint.sh
COPY --chmod=0755 deploy/healthcheck.sh /usr/local/bin/af-healthcheck
USER 10001:10001
WORKDIR /home/af
# A named volume mounted here starts out owned by the unprivileged user (the store's SQLite).
VOLUME ["/data"]
# The live viewer's web page (the other services only make outbound Zenoh connections).
EXPOSE 8080
HEALTHCHECK --interval=15s --timeout=10s --start-period=30s --retries=3 CMD ["af-healthcheck"]
ENTRYPOINT ["docker-entrypoint.sh"]
CMD ["--help"]
