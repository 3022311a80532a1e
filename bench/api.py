"""``robofarm bench api``: the REST API under the dashboard's read load.

A real ``robofarm serve`` (uvicorn, a subprocess on a free loopback port) answers a mix
of the requests the dashboard polls (``GET /runs``, a run's progress, generations and
best robots, a page of its robots, one robot and its learning curve, ``/studies``) from
``clients`` concurrent keep-alive connections, for a bounded time and number of requests.
The database holds a finished run of 200 robots with learning, written by the real
coordinator (``robofarm run --local`` with tiny trials: a short duration and a learning
budget of 2), built in a temporary directory that lives as long as the bench.

Three phases, each reported as requests/s, p50/p95/p99 latency and errors, in steady
state (each server first answers every distinct request of the mix once, then a warm-up):

* ``finished``: only the finished run, no coordinator anywhere;
* ``driven_elsewhere``: while a ``robofarm coordinator --local`` in another process drives
  a second run on the same database (the server has ``--no-coordinator``);
* ``driven_in_process``: while the server's own coordinator (``robofarm serve --local``)
  drives one.

While a run is driven, the run-level requests alternate between the finished run and the
live one, as a dashboard watching it would poll both. The load generator is a small
asyncio HTTP/1.1 client in this process (cheap: the machine may have 2 cores, shared
with the server and the coordinator); its own CPU time and the server's are reported
too, so a figure can be read against what the client took.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.util
import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["bench_api", "load"]

HOST = "127.0.0.1"

FINISHED_RUN: dict[str, int | float] = {  # 20 + 9 x 20 = 200 robots, 2 samples of 0.5 s each
    "population_size": 20,
    "offspring_size": 20,
    "generations": 9,
    "tournament_size": 4,
    "learning_budget": 2,
    "duration": 0.5,
}
QUICK_RUN = {**FINISHED_RUN, "population_size": 8, "offspring_size": 8, "generations": 2}
LIVE_RUN = {**FINISHED_RUN, "generations": 500}
"""The run driven while the API is loaded: far longer than a phase; cancelled after it."""


@dataclass(slots=True)
class Tally:
    """What one phase's clients saw: each request's latency (seconds), by kind."""

    latencies: list[float] = field(default_factory=list)
    by_kind: dict[str, list[float]] = field(default_factory=dict)
    errors: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    failures: dict[str, int] = field(default_factory=dict)
    """Requests that got no answer, by the client's exception."""
    bytes: int = 0


class _Connection:
    """One keep-alive HTTP/1.1 connection: a request out, its whole response back."""

    def __init__(self, host: str, port: int) -> None:
        self.host = host
        self.port = port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def get(self, path: str) -> tuple[int, bytes]:
        if self.writer is None or self.reader is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        request = f"GET {path} HTTP/1.1\r\nHost: {self.host}\r\nAccept: application/json\r\n\r\n"
        self.writer.write(request.encode("ascii"))
        head = await self.reader.readuntil(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        status = int(lines[0].split(" ", 2)[1])
        headers = {}
        for line in lines[1:]:
            name, _, value = line.partition(":")
            headers[name.strip().lower()] = value.strip()
        if headers.get("transfer-encoding", "").lower() == "chunked":
            body = bytearray()
            while True:
                size = int((await self.reader.readuntil(b"\r\n")).split(b";")[0], 16)
                chunk = await self.reader.readexactly(size + 2)
                if size == 0:
                    break
                body += chunk[:-2]
            data = bytes(body)
        else:
            data = await self.reader.readexactly(int(headers.get("content-length", "0")))
        if headers.get("connection", "").lower() == "close":
            self.close()
        return status, data

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.reader = self.writer = None


async def _client(
    port: int,
    paths: Iterator[tuple[str, str]],
    deadline: float,
    budget: list[int],
    tally: Tally,
) -> None:
    connection = _Connection(HOST, port)
    try:
        while time.perf_counter() < deadline and budget[0] > 0:
            item = next(paths, None)
            if item is None:
                break
            budget[0] -= 1
            kind, path = item
            started = time.perf_counter()
            try:
                status, body = await connection.get(path)
            except (OSError, asyncio.IncompleteReadError, ValueError, IndexError) as error:
                connection.close()
                status, body = 0, b""
                name = type(error).__name__
                tally.failures[name] = tally.failures.get(name, 0) + 1
            elapsed = time.perf_counter() - started
            tally.latencies.append(elapsed)
            tally.by_kind.setdefault(kind, []).append(elapsed)
            tally.statuses[str(status)] = tally.statuses.get(str(status), 0) + 1
            tally.bytes += len(body)
            if not 200 <= status < 300:
                tally.errors += 1
    finally:
        connection.close()


def _percentile(sorted_values: Sequence[float], q: float) -> float:
    """The nearest-rank ``q``-quantile (0 < q <= 1) of an ascending list, in ms."""
    if not sorted_values:
        return float("nan")
    rank = max(1, min(len(sorted_values), math.ceil(q * len(sorted_values) - 1e-9)))
    return round(1000 * sorted_values[rank - 1], 2)


def _summary(values: Sequence[float], seconds: float) -> dict[str, object]:
    ordered = sorted(values)
    return {
        "requests": len(ordered),
        "requests_per_s": round(len(ordered) / seconds, 1) if seconds > 0 else None,
        "p50_ms": _percentile(ordered, 0.50),
        "p95_ms": _percentile(ordered, 0.95),
        "p99_ms": _percentile(ordered, 0.99),
    }


def load(
    port: int,
    paths: Iterator[tuple[str, str]],
    *,
    clients: int,
    seconds: float,
    max_requests: int,
) -> dict[str, object]:
    """``clients`` connections to ``HOST:port`` sending the ``(kind, path)`` GETs of
    ``paths`` back to back for at most ``seconds`` and ``max_requests`` requests in all;
    their throughput, latency quantiles, errors (no answer, or not 2xx) and statuses."""
    tally = Tally()

    async def main() -> float:
        deadline = time.perf_counter() + seconds
        budget = [max_requests]
        started = time.perf_counter()
        await asyncio.gather(
            *(_client(port, paths, deadline, budget, tally) for _ in range(clients))
        )
        return time.perf_counter() - started

    cpu = time.process_time()
    wall = asyncio.run(main())
    report = _summary(tally.latencies, wall)
    report.update(
        {
            "seconds": round(wall, 2),
            "errors": tally.errors,
            "statuses": dict(sorted(tally.statuses.items())),
            "failures": dict(sorted(tally.failures.items())),
            "mean_response_bytes": round(tally.bytes / max(1, len(tally.latencies))),
            "client_cpu_s": round(time.process_time() - cpu, 2),
            "by_kind": {
                kind: _summary(values, wall) for kind, values in sorted(tally.by_kind.items())
            },
        }
    )
    return report


def dashboard_mix(
    finished: int, robots: int, *, live: int | None = None, seed: int = 0
) -> Iterator[tuple[str, str]]:
    """An endless mix of the dashboard's reads: per refresh it lists the runs, polls a
    run's progress, generations and best five, and the studies; opening a robot reads it
    and its learning curve; the media strip pages through a run's robots. Run-level
    requests alternate between ``finished`` and ``live`` when there is a live run; robot
    requests go to the finished run (whose ``robots`` robots all exist)."""
    rng = random.Random(seed)
    runs = [finished] if live is None else [finished, live]
    turn = 0
    while True:
        turn += 1
        run = runs[turn % len(runs)]
        yield "runs", "/runs?limit=1000&offset=0"
        yield "progress", f"/runs/{run}"
        yield "generations", f"/runs/{run}/generations"
        yield "best", f"/runs/{run}/best?limit=5"
        yield "studies", "/studies"
        robot = rng.randrange(robots)
        yield "robot", f"/runs/{finished}/robots/{robot}"
        yield "samples", f"/runs/{finished}/robots/{robot}/samples"
        yield "progress", f"/runs/{run}"
        yield "robots_page", f"/runs/{finished}/robots?limit=100&offset={rng.randrange(2) * 100}"


# ---- processes ---------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((HOST, 0))
        port: int = sock.getsockname()[1]
        return port


def _robofarm(*args: str) -> list[str]:
    return [sys.executable, "-m", "robofarm", *args]


def _settings(config: Mapping[str, object]) -> list[str]:
    return [arg for key, value in config.items() for arg in ("--set", f"{key}={value}")]


def build_database(directory: Path, *, quick: bool, seed: int = 0) -> tuple[str, int, int]:
    """A SQLite database in ``directory`` holding one finished run with learning, driven
    by the real coordinator: its URL, the run's id and its robots."""
    url = f"sqlite:///{directory / 'api.sqlite'}"
    config = QUICK_RUN if quick else FINISHED_RUN
    done = subprocess.run(
        _robofarm("run", "--local", "--json", "--db", url, "--seed", str(seed), *_settings(config)),
        capture_output=True,
        text=True,
        check=False,
        cwd=directory,
        timeout=600,
    )
    if done.returncode != 0:
        raise RuntimeError(f"robofarm run failed ({done.returncode}): {done.stderr[-2000:]}")
    summary = json.loads(done.stdout)
    robots = int(config["population_size"])
    robots += int(config["generations"]) * int(config["offspring_size"])
    return url, int(summary["run"]), robots


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (Linux), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@contextlib.contextmanager
def _process(argv: list[str], directory: Path, name: str) -> Iterator[subprocess.Popen[bytes]]:
    """``argv`` running (its output in ``directory/name.log``); SIGTERM, then SIGKILL, after."""
    with open(directory / f"{name}.log", "wb") as log:
        process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=directory)
        try:
            yield process
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
                try:
                    process.wait(timeout=40)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


def _request(port: int, method: str, path: str, body: object = None) -> tuple[int, object]:
    import httpx

    with httpx.Client(base_url=f"http://{HOST}:{port}", timeout=30) as client:
        response = client.request(method, path, json=body)
    try:
        return response.status_code, response.json()
    except ValueError:
        return response.status_code, None


def _wait_until_up(port: int, process: subprocess.Popen[bytes], directory: Path) -> None:
    import httpx

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            log = (directory / "serve.log").read_text(errors="replace")[-2000:]
            raise RuntimeError(f"robofarm serve exited ({process.returncode}): {log}")
        with contextlib.suppress(httpx.HTTPError):
            if _request(port, "GET", "/health")[0] == 200:
                return
        time.sleep(0.2)
    raise RuntimeError("robofarm serve: not up after 120 s")


def _start_live_run(port: int, seed: int) -> int:
    """Queue the long run through the API and wait until a coordinator has it going."""
    status, run = _request(
        port, "POST", "/runs", {"preset": "quick", "seed": seed, "overrides": LIVE_RUN}
    )
    if status != 201 or not isinstance(run, dict):
        raise RuntimeError(f"POST /runs: {status} {run}")
    run_id = int(run["id"])
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        _, progress = _request(port, "GET", f"/runs/{run_id}")
        if isinstance(progress, dict) and progress.get("robots_done", 0) > 0:
            return run_id
        time.sleep(0.3)
    raise RuntimeError(f"run {run_id}: no coordinator drove it within 120 s")


@dataclass(frozen=True, slots=True)
class _Phase:
    clients: int
    seconds: float
    max_requests: int
    warmup_seconds: float


def every_request(finished: int, robots: int) -> Iterator[tuple[str, str]]:
    """Each distinct request of ``dashboard_mix`` about the finished run, once."""
    yield from (
        ("progress", f"/runs/{finished}"),
        ("generations", f"/runs/{finished}/generations"),
        ("best", f"/runs/{finished}/best?limit=5"),
    )
    for offset in (0, 100):
        yield "robots_page", f"/runs/{finished}/robots?limit=100&offset={offset}"
    for robot in range(robots):
        yield "robot", f"/runs/{finished}/robots/{robot}"
        yield "samples", f"/runs/{finished}/robots/{robot}/samples"


def _measure(
    port: int,
    server: subprocess.Popen[bytes],
    phase: _Phase,
    mix: Iterator[tuple[str, str]],
    prime: Iterator[tuple[str, str]],
) -> dict[str, object]:
    """Steady state: every distinct request once (a server caches what it can), a warm-up
    of the mix, then the measured load."""
    load(port, prime, clients=phase.clients, seconds=60.0, max_requests=10**9)
    load(port, mix, clients=phase.clients, seconds=phase.warmup_seconds, max_requests=10**9)
    cpu = _cpu_seconds(server.pid)
    report = load(
        port, mix, clients=phase.clients, seconds=phase.seconds, max_requests=phase.max_requests
    )
    after = _cpu_seconds(server.pid)
    if cpu is not None and after is not None:
        report["server_cpu_s"] = round(after - cpu, 2)
    return report


def _serve_argv(url: str, port: int, *, in_process: bool) -> list[str]:
    argv = _robofarm("serve", "--host", HOST, "--port", str(port), "--db", url)
    return argv + (["--local", "--poll", "0.5"] if in_process else ["--no-coordinator"])


def bench_api(
    *, quick: bool = False, clients: int = 20, seconds: float | None = None, seed: int = 0
) -> dict[str, object]:
    """Every phase of the module docstring, and the in-process coordinator's cost."""
    if isinstance(clients, bool) or not isinstance(clients, int) or clients < 1:
        raise ValueError(f"clients: must be an integer >= 1, got {clients!r}")
    if seconds is not None and not seconds > 0:
        raise ValueError(f"seconds: must be > 0, got {seconds!r}")
    phase = _Phase(
        clients=clients,
        seconds=seconds if seconds is not None else (1.5 if quick else 10.0),
        max_requests=2_000 if quick else 50_000,
        warmup_seconds=0.5 if quick else 2.0,
    )
    load_before = [round(x, 2) for x in os.getloadavg()]
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-api-") as tmp:
        directory = Path(tmp)
        built = time.perf_counter()
        url, finished, robots = build_database(directory, quick=quick, seed=seed)
        build_seconds = time.perf_counter() - built
        phases: dict[str, dict[str, object]] = {}

        port = _free_port()
        with _process(_serve_argv(url, port, in_process=False), directory, "serve") as server:
            _wait_until_up(port, server, directory)
            phases["finished"] = _measure(
                port,
                server,
                phase,
                dashboard_mix(finished, robots, seed=seed),
                every_request(finished, robots),
            )
            coordinator = _robofarm("coordinator", "--local", "--poll", "0.5", "--db", url)
            with _process(coordinator, directory, "coordinator"):
                live = _start_live_run(port, seed + 1)
                mix = dashboard_mix(finished, robots, live=live, seed=seed)
                prime = every_request(finished, robots)
                phases["driven_elsewhere"] = _measure(port, server, phase, mix, prime)
                _request(port, "POST", f"/runs/{live}/cancel")

        port = _free_port()
        with _process(_serve_argv(url, port, in_process=True), directory, "serve") as server:
            _wait_until_up(port, server, directory)
            live = _start_live_run(port, seed + 2)
            mix = dashboard_mix(finished, robots, live=live, seed=seed)
            prime = every_request(finished, robots)
            phases["driven_in_process"] = _measure(port, server, phase, mix, prime)
            _request(port, "POST", f"/runs/{live}/cancel")

    def rate(name: str) -> float:
        value = phases[name]["requests_per_s"]
        return float(value) if isinstance(value, int | float) else float("nan")

    return {
        "quick": quick,
        "clients": clients,
        "robots": robots,
        "host": {
            "cpus": os.cpu_count(),
            "load_average_before": load_before,
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
            "uvicorn_http": "httptools" if importlib.util.find_spec("httptools") else "h11",
            "uvicorn_loop": "uvloop" if importlib.util.find_spec("uvloop") else "asyncio",
        },
        "build_seconds": round(build_seconds, 1),
        **phases,
        "in_process_over_finished": round(rate("driven_in_process") / rate("finished"), 3),
        "in_process_over_elsewhere": round(rate("driven_in_process") / rate("driven_elsewhere"), 3),
    }
