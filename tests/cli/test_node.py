"""``robofarm node``: the commands that start a farm's machines refuse unsafe setups."""

from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from tests.conftest import robofarm_command, run_cli


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    return {**env, **extra}


def test_token_is_new_hex_owner_only_and_never_overwritten(tmp_path: Path) -> None:
    out = tmp_path / "secrets" / "ray_token"
    first = run_cli("node", "token", "--out", str(out))
    assert first.returncode == 0, first.stderr
    token = out.read_text().strip()
    assert len(token) == 64 and int(token, 16) >= 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    again = run_cli("node", "token", "--out", str(out))
    assert again.returncode == 2
    assert again.stderr.count("\n") == 1 and "exists" in again.stderr
    assert out.read_text().strip() == token
    printed = run_cli("node", "token").stdout.strip()
    assert len(printed) == 64 and printed != token


def test_a_node_without_a_token_does_not_start(tmp_path: Path) -> None:
    for role in ("head", "worker"):
        out = run_cli("node", role, "--address", "10.0.0.1:6379", env=_env(HOME=str(tmp_path)))
        assert out.returncode == 2
        assert out.stderr.count("\n") == 1 and "RAY_AUTH_TOKEN_PATH" in out.stderr
    empty = tmp_path / "empty"
    empty.write_text("")
    out = run_cli("node", "head", env=_env(RAY_AUTH_TOKEN_PATH=str(empty)))
    assert out.returncode == 2 and "empty" in out.stderr


def test_a_node_with_auth_switched_off_does_not_start(tmp_path: Path) -> None:
    token = tmp_path / "t"
    token.write_text("ab" * 32)
    out = run_cli(
        "node", "head", env=_env(RAY_AUTH_TOKEN_PATH=str(token), RAY_AUTH_MODE="disabled")
    )
    assert out.returncode == 1
    assert "RAY_AUTH_MODE=disabled" in out.stderr and "Traceback" not in out.stderr


def test_worker_needs_the_heads_address_and_only_the_head_serves(tmp_path: Path) -> None:
    token = tmp_path / "t"
    token.write_text("ab" * 32)
    env = _env(RAY_AUTH_TOKEN_PATH=str(token))
    out = run_cli("node", "worker", env=env)
    assert out.returncode == 2 and "--address" in out.stderr
    out = run_cli("node", "worker", "--address", "h:1", "--serve", env=env)
    assert out.returncode == 2 and "--serve" in out.stderr


def test_env_prints_the_settings_as_exports() -> None:
    out = run_cli("node", "env")
    assert out.returncode == 0
    assert "export RAY_AUTH_MODE=token" in out.stdout
    assert "export RAY_grpc_client_keepalive_time_ms=" in out.stdout


def test_a_head_on_a_taken_port_is_one_line(tmp_path: Path) -> None:
    import socket

    token = tmp_path / "t"
    token.write_text("ab" * 32)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = run_cli("node", "head", "--port", str(port), env=_env(RAY_AUTH_TOKEN_PATH=str(token)))
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and f"--port {port}: already in use" in out.stderr


def test_a_worker_of_other_physics_does_not_join_and_says_what_it_simulates(
    tmp_path: Path,
) -> None:
    from robofarm.worker.stack import current

    token = tmp_path / "t"
    token.write_text("ab" * 32)
    env = _env(RAY_AUTH_TOKEN_PATH=str(token))
    other = "0123456789abcdef"
    out = run_cli("node", "worker", "--address", "127.0.0.1:1", "--physics", other, env=env)
    assert out.returncode == 3, out.stderr  # before it looks for the head at all
    here = current(native_filter=False)
    assert out.stderr.count("\n") == 1
    assert out.stderr.startswith("robofarm node: not joining: ")
    assert f"simulates physics {here.fingerprint} (" in out.stderr
    assert f"mujoco {here.physics_parts()['mujoco']}" in out.stderr
    assert f"not this job's {other}" in out.stderr


def test_a_fingerprint_is_checked_as_given(tmp_path: Path) -> None:
    out = run_cli("node", "worker", "--address", "h:1", "--physics", "4.0.1")
    assert out.returncode == 2 and "--physics" in out.stderr and "fingerprint" in out.stderr


def test_ip_prints_the_address_other_nodes_reach_this_machine_at() -> None:
    import ipaddress

    out = run_cli("node", "ip")
    assert out.returncode == 0, out.stderr
    ipaddress.ip_address(out.stdout.strip())  # one address, nothing else


def _processes_naming(text: str) -> list[str]:
    """Every process whose command line contains ``text``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if entry.name.isdigit() and text in cmdline:
            found.append(f"{entry.name}: {cmdline[:120]}")
    return found


@pytest.mark.ray
def test_a_node_stops_on_sigterm_without_rays_drain(tmp_path: Path) -> None:
    """Ray's ``ray start --block`` drained its node for 30 s on SIGTERM (for Ray Serve) and
    every stop, a Slurm job's requeue among them, waited that long; now the node and every
    process it started end at once, and exit 0."""
    token = tmp_path / "t"
    token.write_text("ab" * 32)
    temp = Path(tempfile.mkdtemp(prefix="rf-", dir="/tmp"))  # Ray's sockets go under it
    node = subprocess.Popen(
        [*robofarm_command(), "node", "head", "--port", "26479", "--num-cpus", "1",
         "--temp-dir", str(temp)],
        env=_env(RAY_AUTH_TOKEN_PATH=str(token)),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    assert node.stdout is not None
    lines = []
    for line in node.stdout:  # until Ray's ready line
        lines.append(line)
        if "Ray runtime started" in line:
            break
    assert node.poll() is None, "".join(lines)
    stopping = time.monotonic()
    node.send_signal(signal.SIGTERM)
    rest, _ = node.communicate(timeout=60)
    took = time.monotonic() - stopping
    assert node.returncode == 0, rest
    assert "Draining" not in rest, rest
    assert took < 20, f"{took:.1f} s to stop: {rest[-2000:]}"  # the drain alone is 30 s
    assert _processes_naming(str(temp)) == []
    shutil.rmtree(temp, ignore_errors=True)


def test_a_temp_dir_too_long_for_rays_sockets_is_one_line(tmp_path: Path) -> None:
    token = tmp_path / "t"
    token.write_text("ab" * 32)
    env = _env(RAY_AUTH_TOKEN_PATH=str(token))
    out = run_cli("node", "head", "--port", "26481", "--temp-dir", "/tmp/" + "x" * 60, env=env)
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and "--temp-dir" in out.stderr and "107" in out.stderr
    assert not (Path("/tmp") / ("x" * 60)).exists()
