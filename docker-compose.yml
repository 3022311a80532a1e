# robofarm on Docker Compose: PostgreSQL, a Ray head that runs the REST API and the
# coordinator, and Ray workers. docs/cluster.md explains every part; in short:
#
#   eval "$(scripts/images)"                      # the images (upstream bases or Debian's)
#   mkdir -p secrets
#   openssl rand -hex 32 > secrets/ray_token      # Ray's token auth: every node and client
#   openssl rand -hex 24 > secrets/pg_password    # PostgreSQL's password
#   openssl rand -hex 32 > secrets/api_token      # the REST API's bearer token (changes)
#   docker-compose up -d --scale ray-worker=2
#   curl -s localhost:8000/health
#
# The API and PostgreSQL are published on the host's loopback only, on ports
# ROBOFARM_API_PORT (8000) and ROBOFARM_POSTGRES_PORT (5432) of the environment; Ray's ports
# are not published at all (workers reach the head over the compose network). To add
# machines outside this compose network, see "Adding machines" in docs/cluster.md.

x-robofarm: &robofarm
  image: robofarm:0.1.0
  build:
    context: .
    # The base: python:3.11-slim, or the Debian one scripts/images makes (it sets this).
    args:
      BASE: ${ROBOFARM_BASE_IMAGE:-python:3.11-slim}
    network: host
  init: true
  # Ray's object store lives in /dev/shm, and only if it fits there: Ray sizes it at 30 % of
  # the host's memory but never below 10 GB of /dev/shm, else it falls back to disk in /tmp
  # (slow). So the store is sized explicitly, below /dev/shm (docs/cluster.md).
  shm_size: ${ROBOFARM_SHM_SIZE:-2gb}
  secrets:
    - ray_token
    - pg_password
  environment: &robofarm-env
    ROBOFARM_DATABASE_URL: postgresql+psycopg://robofarm@postgres:5432/robofarm
    ROBOFARM_DATABASE_PASSWORD_FILE: /run/secrets/pg_password
    RAY_AUTH_MODE: token
    RAY_AUTH_TOKEN_PATH: /run/secrets/ray_token
    RAY_USAGE_STATS_ENABLED: "0"
    # The object store's size in bytes: at most 95 % of shm_size, or Ray takes /tmp instead.
    RAY_DEFAULT_OBJECT_STORE_MAX_MEMORY_BYTES: ${ROBOFARM_OBJECT_STORE_BYTES:-1000000000}
    # A cut link is noticed in ~30 s, not gRPC's default 300 s + 120 s (coordinator/rayenv.py).
    RAY_grpc_keepalive_time_ms: "10000"
    RAY_grpc_keepalive_timeout_ms: "20000"
    RAY_grpc_client_keepalive_time_ms: "10000"
    RAY_grpc_client_keepalive_timeout_ms: "20000"
    RAY_health_check_initial_delay_ms: "5000"
    RAY_health_check_period_ms: "3000"
    RAY_health_check_timeout_ms: "10000"
    RAY_health_check_failure_threshold: "5"
    # Debian's Python 3.11.x in the image joins hosts' 3.11.y (coordinator/rayenv.py).
    RAY_DEFAULT_PYTHON_VERSION_MATCH_LEVEL: minor
    # A node stops at once on SIGTERM, not after Ray Serve's 30-s drain (coordinator/rayenv.py).
    RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S: "0"

services:
  postgres:
    # postgres:16, or Debian's PostgreSQL 15 as scripts/images builds it where no registry
    # answers (it sets this).
    image: ${ROBOFARM_POSTGRES_IMAGE:-postgres:16}
    environment:
      POSTGRES_USER: robofarm
      POSTGRES_DB: robofarm
      POSTGRES_PASSWORD_FILE: /run/secrets/pg_password
    secrets:
      - pg_password
    volumes:
      - pgdata:/var/lib/postgresql/data
    ports:
      - "127.0.0.1:${ROBOFARM_POSTGRES_PORT:-5432}:5432"  # for analysis from this host: psql, pandas (docs/schema.md)
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U robofarm -d robofarm"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  ray-head:
    <<: *robofarm
    hostname: ray-head
    # Ray's head node, then `robofarm serve` (API on :8000 and a coordinator) once Ray is up.
    # The head offers one CPU to tasks; the coordinator and the API need little.
    # Off loopback `robofarm serve` needs a token: changes need `Authorization: Bearer` with
    # the one in secrets/api_token (reads too with ROBOFARM_API_AUTH_READS: "1").
    command: ["robofarm", "node", "head", "--num-cpus", "1", "--serve", "--api-host", "0.0.0.0"]
    secrets:
      - ray_token
      - pg_password
      - api_token
    environment:
      <<: *robofarm-env
      ROBOFARM_API_TOKEN_FILE: /run/secrets/api_token
    ports:
      - "127.0.0.1:${ROBOFARM_API_PORT:-8000}:8000"  # the REST API (a bearer token for changes)
    depends_on:
      postgres:
        condition: service_healthy
    stop_grace_period: 45s
    restart: unless-stopped

  ray-worker:
    <<: *robofarm
    # Every CPU of the container; scale with `docker-compose up -d --scale ray-worker=N`.
    command: ["robofarm", "node", "worker", "--address", "ray-head:6379"]
    depends_on:
      - ray-head
    stop_grace_period: 45s
    restart: unless-stopped

volumes:
  pgdata:

secrets:
  ray_token:
    file: ./secrets/ray_token
  pg_password:
    file: ./secrets/pg_password
  api_token:
    file: ./secrets/api_token
