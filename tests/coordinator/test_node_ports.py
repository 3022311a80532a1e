"""``robofarm node head --port`` among Ray's worker ports is one line, not Ray's traceback;
and the secrets the compose instructions write are never committed."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from robofarm.coordinator.node import RAY_WORKER_PORTS, NodeError, check_port_free
from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("port", [10002, 12345, 19999])
def test_a_head_port_among_rays_worker_ports_is_refused(port: int) -> None:
    with pytest.raises(NodeError, match=rf"--port {port}: inside Ray's worker ports 10002-19999"):
        check_port_free(port)
    assert RAY_WORKER_PORTS == (10002, 19999)


def test_the_command_says_it_in_one_line(tmp_path: Path) -> None:
    token = tmp_path / "t"
    token.write_text("ab" * 32)
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    out = run_cli("node", "head", "--port", "15000", env={**env, "RAY_AUTH_TOKEN_PATH": str(token)})
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "inside Ray's worker ports" in out.stderr


def test_gitignore_covers_secrets() -> None:
    for path in ("secrets/ray_token", "secrets/postgres_password"):
        checked = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT, check=False)
        assert checked.returncode == 0, path
