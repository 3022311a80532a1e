"""Every Ray cluster robofarm starts has token auth and network settings for real links."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from robofarm.coordinator.errors import FarmError
from robofarm.coordinator.rayenv import CLUSTER_ENV, apply_cluster_env, shell_exports


def test_defaults_fill_in_but_never_override_the_users_settings() -> None:
    env = {"RAY_grpc_keepalive_time_ms": "2500"}
    apply_cluster_env(env)
    assert env["RAY_grpc_keepalive_time_ms"] == "2500"
    assert (
        env["RAY_grpc_client_keepalive_time_ms"] == CLUSTER_ENV["RAY_grpc_client_keepalive_time_ms"]
    )
    assert env["RAY_AUTH_MODE"] == "token"
    # gRPC's default is 300 s: a cut link must be noticed much sooner than that.
    assert int(env["RAY_grpc_client_keepalive_time_ms"]) <= 30_000


@pytest.mark.parametrize("mode", ["disabled", "none", ""])
def test_auth_switched_off_is_refused_naming_the_variable(mode: str) -> None:
    with pytest.raises(FarmError, match=f"^RAY_AUTH_MODE={mode}: "):
        apply_cluster_env({"RAY_AUTH_MODE": mode})


def test_exports_are_shell_lines_of_every_setting() -> None:
    lines = shell_exports().splitlines()
    assert len(lines) == len(CLUSTER_ENV)
    assert all(line.startswith("export RAY_") and "=" in line for line in lines)


_EMBEDDED = textwrap.dedent(
    """
    import sys, ray
    from robofarm.coordinator.dispatch import RayDispatcher
    d = RayDispatcher(num_cpus=1)
    print(ray.get_runtime_context().gcs_address, flush=True)
    sys.stdin.read()
    d.close()
    """
)

_CLIENT = textwrap.dedent(
    """
    import sys, ray
    try:
        ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
    except ray.exceptions.AuthenticationError:
        print("refused")
    else:
        print("connected", ray.cluster_resources().get("CPU"))
    """
)


@pytest.mark.ray
def test_the_embedded_cluster_refuses_a_client_without_its_token(tmp_path: Path) -> None:
    home, stranger = tmp_path / "home", tmp_path / "stranger"
    home.mkdir()
    stranger.mkdir()
    base = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    root = str(Path(__file__).resolve().parents[2])
    base["PYTHONPATH"] = root
    embedded = subprocess.Popen(
        [sys.executable, "-c", _EMBEDDED],
        env={**base, "HOME": str(home)},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert embedded.stdout is not None
        address = embedded.stdout.readline().strip()
        assert address, "the embedded cluster did not start"
        token = home / ".ray" / "auth_token"
        assert token.read_text().strip(), "ray.init generated no token"

        def client(**env: str) -> str:
            out = subprocess.run(
                [sys.executable, "-c", _CLIENT, address],
                env={**base, "HOME": str(stranger), **env},
                capture_output=True,
                text=True,
                timeout=120,
            )
            return out.stdout.strip()

        assert client() == "refused"
        assert client(RAY_AUTH_TOKEN="0" * 64) == "refused"
        assert client(RAY_AUTH_TOKEN_PATH=str(token)) == "connected 1.0"
    finally:
        if embedded.stdin is not None:
            embedded.stdin.close()
        embedded.wait(timeout=60)
