"""The environment every Ray process of a robofarm cluster runs with.

Ray reads its settings from ``RAY_<name>`` variables in each process (driver, raylet, GCS,
workers), and a process it spawns inherits them. Two of Ray 2.61's defaults hurt a farm:

- gRPC keepalive pings only after 300 s of silence, with a 120 s timeout. A link that
  silently stops carrying packets (a switch port, a cloud network partition) is noticed only
  then: until that, a task's owner waits for the cut-off worker's reply and the run stalls
  for minutes (seen in ``tests/farm``: more than two minutes).
- Token authentication is on by default in 2.61 (``RAY_AUTH_MODE=token``), but a user's
  environment can switch it off; robofarm never starts or joins a cluster that way, because
  anyone who reaches an unauthenticated cluster's ports can run code on it.

The values here are for real networks: a dead link is noticed within about 30 s, a busy
machine is not declared dead for a missed ping. A variable the user has set is kept.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping

from robofarm.coordinator.errors import FarmError

# Keepalive: ping after 10 s of silence, give up 20 s later. Health checks keep Ray's own
# defaults (every 3 s, 10 s timeout, 5 misses); they are listed so the docs and the compose
# file show one complete set.
NETWORK_ENV: Mapping[str, str] = {
    "RAY_grpc_keepalive_time_ms": "10000",
    "RAY_grpc_keepalive_timeout_ms": "20000",
    "RAY_grpc_client_keepalive_time_ms": "10000",
    "RAY_grpc_client_keepalive_timeout_ms": "20000",
    "RAY_health_check_initial_delay_ms": "5000",
    "RAY_health_check_period_ms": "3000",
    "RAY_health_check_timeout_ms": "10000",
    "RAY_health_check_failure_threshold": "5",
}

SECURITY_ENV: Mapping[str, str] = {
    "RAY_AUTH_MODE": "token",
    "RAY_USAGE_STATS_ENABLED": "0",
}

# Ray refuses a node or driver whose Python differs from the head's in the patch release
# (3.11.2 against 3.11.7), but a farm of one physics only needs the same minor version (the
# fingerprint's rule, worker/stack.py): Debian's Python in the image and a venv on a host
# then make one cluster. A patch difference is still logged.
VERSION_ENV: Mapping[str, str] = {
    "RAY_DEFAULT_PYTHON_VERSION_MATCH_LEVEL": "minor",
}

# On SIGTERM, Ray 2.61's `ray start --block` drains its node for up to 30 s before stopping
# it, so that Ray Serve's replicas can move first. A robofarm task (a robot's trials) outlasts
# any such wait and is retried on another node anyway, so the drain only delayed every stop:
# each requeue of a Slurm job by its KillWait (the node's processes waited for SIGKILL), a
# `docker compose stop` past its grace, a node stopped by hand.
SHUTDOWN_ENV: Mapping[str, str] = {
    "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0",
}

CLUSTER_ENV: Mapping[str, str] = {**NETWORK_ENV, **SECURITY_ENV, **VERSION_ENV, **SHUTDOWN_ENV}


def apply_cluster_env(environ: MutableMapping[str, str]) -> None:
    """Fill in the cluster settings the user has not set; refuse auth switched off."""
    mode = environ.get("RAY_AUTH_MODE", "token")
    if mode != "token":
        raise FarmError(
            f"RAY_AUTH_MODE={mode}: robofarm runs Ray only with token authentication; unset "
            "RAY_AUTH_MODE (anyone who reaches an unauthenticated cluster can run code on it)"
        )
    for key, value in CLUSTER_ENV.items():
        environ.setdefault(key, value)


def shell_exports() -> str:
    """``export`` lines for the docs and for nodes started by hand with ``ray start``."""
    return "\n".join(f"export {key}={value}" for key, value in CLUSTER_ENV.items())
