"""``robofarm serve`` as a real process: uvicorn, the API over HTTP, a coordinator, a signal."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from typing import Any

import httpx
import pytest

from tests.conftest import TINY, robofarm_command, run_cli


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def _poll(
    client: httpx.Client, url: str, *, until: str, timeout: float, process: subprocess.Popen[str]
) -> dict[str, Any]:
    """GET ``url`` until its ``status`` is ``until`` (the server may still be starting)."""
    deadline = time.monotonic() + timeout
    last: object = None
    while time.monotonic() < deadline:
        assert process.poll() is None, "robofarm serve exited early"
        try:
            response = client.get(url)
        except httpx.TransportError as error:  # not listening yet
            last = error
        else:
            body: dict[str, Any] = response.json()
            if response.status_code == 200 and body.get("status") == until:
                return body
            last = body
        time.sleep(0.25)
    raise AssertionError(f"{url}: not {until!r} after {timeout} s; last: {last}")


@pytest.mark.slow
def test_serve_launches_drives_and_reports_a_run_then_stops_cleanly(tmp_path) -> None:  # type: ignore[no-untyped-def]
    port = _free_port()
    url = f"sqlite:///{tmp_path / 'serve.sqlite'}"
    command = [*robofarm_command(), "serve", "--local", "--port", str(port), "--db", url]
    process = subprocess.Popen(
        [*command, "--poll", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base, timeout=10) as client:
            health = _poll(client, "/health", until="ok", timeout=60, process=process)
            assert health == {"status": "ok", "database": "sqlite"}
            created = client.post(
                "/runs", json={"preset": "quick", "overrides": TINY, "seed": 5, "name": "e2e"}
            )
            assert created.status_code == 201, created.text
            run_id = created.json()["id"]
            done = _poll(client, f"/runs/{run_id}", until="finished", timeout=120, process=process)
            assert done["generation"] == done["last_generation"] == TINY["generations"]
            assert done["fraction_done"] == 1.0 and done["best_so_far"] is not None
            generations = client.get(f"/runs/{run_id}/generations").json()
            assert [g["generation"] for g in generations] == [0, 1, 2]
            assert [g["evaluations"] for g in generations] == [8, 16, 24]
            assert all(g["diversity"] is not None for g in generations)
            assert all(g["diversity_paper"] is not None for g in generations)
            assert generations[-1]["best_so_far"] == done["best_so_far"]
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert f"run {run_id}: finished at generation 2" in stderr
    assert stderr.rstrip().endswith("robofarm serve: stopped")
    listing = run_cli("runs", "--db", url).stdout  # the database is fine for the next user
    assert "finished" in listing and "e2e" in listing


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--port", "70000"), "--port 70000: must be a port number 1-65535"),
        (("--no-coordinator", "--local"), "--local: only with a coordinator"),
        (("--db", "mysql://x"), "database url: unsupported dialect 'mysql'"),
        (("--host", "no-such-host.invalid"), "--host 'no-such-host.invalid': cannot resolve"),
    ],
)
def test_bad_input_exits_2_with_one_line(args: tuple[str, ...], message: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    db_args = () if "--db" in args else ("--db", f"sqlite:///{tmp_path / 'x.sqlite'}")
    out = run_cli("serve", *args, *db_args, timeout=60)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr


def test_a_taken_port_exits_2_naming_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        url = f"sqlite:///{tmp_path / 'x.sqlite'}"
        out = run_cli("serve", "--no-coordinator", "--port", str(port), "--db", url, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == (
        f"robofarm: error: --port {port}: cannot listen on 127.0.0.1 (Address already in use)"
    )


def _serve_without_token(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROBOFARM_API_")}
    return subprocess.run(
        [*robofarm_command(), "serve", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )


def test_off_loopback_without_a_token_exits_2_before_binding(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    with socket.socket() as taken:  # the port is taken: binding first would say so instead
        taken.bind(("0.0.0.0", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        out = _serve_without_token("--host", "0.0.0.0", "--port", port, "--db", url)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip() == (
        "robofarm: error: --host 0.0.0.0: not loopback, so the API needs a token: "
        "set ROBOFARM_API_TOKEN or --token-file PATH"
    )


@pytest.mark.parametrize("content", ["", "  \n"])
def test_an_empty_token_file_exits_2_naming_it(tmp_path, content: str) -> None:  # type: ignore[no-untyped-def]
    token = tmp_path / "api_token"
    token.write_text(content)
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    out = _serve_without_token("--host", "0.0.0.0", "--token-file", str(token), "--db", url)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip() == f"robofarm: error: --token-file {token}: empty"


def test_the_token_comes_from_the_flag_the_variable_or_its_file(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from robofarm.api.serve import ServeError, api_token, is_loopback

    for name in ("ROBOFARM_API_TOKEN", "ROBOFARM_API_TOKEN_FILE"):
        monkeypatch.delenv(name, raising=False)
    assert api_token(None) is None
    path = tmp_path / "token"
    path.write_text(" abc \n")
    assert api_token(path) == "abc"
    monkeypatch.setenv("ROBOFARM_API_TOKEN_FILE", str(path))
    assert api_token(None) == "abc"
    monkeypatch.setenv("ROBOFARM_API_TOKEN", " xyz ")
    assert api_token(None) == "xyz"
    monkeypatch.setenv("ROBOFARM_API_TOKEN", "")
    with pytest.raises(ServeError, match="ROBOFARM_API_TOKEN: empty"):
        api_token(None)
    with pytest.raises(ServeError, match="cannot read it"):
        api_token(tmp_path / "missing")
    assert all(map(is_loopback, ["127.0.0.1", "127.1.2.3", "::1", "[::1]", "localhost"]))
    assert not any(map(is_loopback, ["0.0.0.0", "::", "10.0.0.1", "example.org"]))
