"""A study (or every queued run and job) as a Slurm batch job that outlives its allocations.

HPC clusters end every job at its time limit and may preempt it, while the paper's study
takes days on hundreds of CPUs. robofarm's leases and resume already make a stopped
coordinator lose nothing; this module writes the batch script that joins them to Slurm:

* each job of it starts a Ray head and workers as ``srun`` steps of the allocation, Ray's
  documented Slurm pattern, with robofarm's own ``robofarm node`` commands (token
  authentication, the farm's network settings, each node's physics checked as it starts);
* its coordinator, ``robofarm slurm-drive`` (``coordinator.allocation``), drives the work
  with ``--concurrent-runs auto`` until it is done;
* Slurm warns of the time limit with SIGUSR1 (``--signal=B:USR1@WARNING``), and the
  script then stops the coordinator as SIGTERM stops one (leases released, nothing lost)
  and requeues the job (``scontrol requeue``; where a cluster forbids requeueing, it
  submits itself again after this job). SIGTERM alone (``scancel``, the end of a
  preemption's grace time) stops it the same way but does not requeue: a cancelled job
  stays cancelled.

Nothing here runs Slurm's commands but ``submit``; the script is plain text a user may
read and keep (``robofarm slurm --out``).
"""

from __future__ import annotations

import math
import re
import shlex
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "REQUEUE",
    "BatchJob",
    "SlurmError",
    "expected_jobs",
    "format_time_limit",
    "parse_time_limit",
    "sbatch_command",
    "sbatch_lines",
    "submit",
]

REQUEUE = 75
"""``robofarm slurm-drive``'s exit code when it stopped with work left and made progress:
the script requeues the job only then (``EX_TEMPFAIL``: try again later)."""

STARTUP_SECONDS = 30
"""What a job spends before its first robot (the steps, Ray's nodes, a look at the
database: about 15 s on the test cluster of docs/hpc.md), counted against its time limit
when the jobs a study needs are estimated."""

_TIME = re.compile(
    r"^(?:(?P<days>\d+)-(?P<dh>\d+)(?::(?P<dm>\d+)(?::(?P<ds>\d+))?)?"
    r"|(?P<a>\d+)(?::(?P<b>\d+)(?::(?P<c>\d+))?)?)$"
)
_FINGERPRINT = re.compile(r"^[0-9a-f]{16}$")
_MEMORY = re.compile(r"^\d+[KMGT]?$")


class SlurmError(ValueError):
    """A batch job cannot be written or submitted as asked: one line naming the option."""


def parse_time_limit(text: str) -> int:
    """Seconds of a Slurm time limit, in any of ``sbatch --time``'s forms: ``minutes``,
    ``minutes:seconds``, ``hours:minutes:seconds``, ``days-hours``,
    ``days-hours:minutes`` and ``days-hours:minutes:seconds``."""
    found = _TIME.match(text.strip())
    if found is None:
        raise SlurmError(
            f"--time {text!r}: not a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH, "
            "D-HH:MM or D-HH:MM:SS); a job that must be requeued needs a finite one"
        )
    parts = found.groupdict()
    if parts["days"] is not None:
        seconds = (
            int(parts["days"]) * 86400
            + int(parts["dh"]) * 3600
            + int(parts["dm"] or 0) * 60
            + int(parts["ds"] or 0)
        )
    elif parts["c"] is not None:
        seconds = int(parts["a"]) * 3600 + int(parts["b"]) * 60 + int(parts["c"])
    elif parts["b"] is not None:
        seconds = int(parts["a"]) * 60 + int(parts["b"])
    else:
        seconds = int(parts["a"]) * 60
    if seconds <= 0:
        raise SlurmError(f"--time {text!r}: must be longer than 0")
    return seconds


def format_time_limit(seconds: int) -> str:
    """``D-HH:MM:SS``, a form every Slurm reads."""
    days, rest = divmod(seconds, 86400)
    hours, rest = divmod(rest, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{days}-{hours:02d}:{minutes:02d}:{secs:02d}"


def expected_jobs(cpu_seconds: float, *, cpus: int, time_limit: int, warning: int) -> int:
    """Jobs of ``cpus`` CPUs and ``time_limit`` seconds that ``cpu_seconds`` of work needs,
    were every CPU busy from each job's start to its warning: a lower bound, since a
    generation's last robots leave CPUs idle (``robofarm bench farm`` measures how many)."""
    if cpu_seconds <= 0:
        return 0
    useful = max(1, time_limit - warning - STARTUP_SECONDS)
    return max(1, math.ceil(cpu_seconds / (cpus * useful)))


def _require(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SlurmError(f"{name}: must be a whole number >= {minimum}, got {value!r}")
    return value


@dataclass(frozen=True, kw_only=True)
class BatchJob:
    """One batch script: where its work is, the allocation it asks for, and how it ends.

    Validated on construction, so a script that Slurm would refuse (or one that could never
    requeue in time) is never written.
    """

    study: int | None
    """The study whose runs it drives; None: every queued run and job of the database."""
    database_url: str
    nodes: int
    cpus_per_node: int
    time_limit: int
    """Seconds (``parse_time_limit``)."""
    script: Path
    """Where the script is written; a job that cannot requeue submits this file again."""
    python: Path
    """The Python with robofarm installed, the same path on every node."""
    tasks_per_node: int = 1
    """Ray nodes per Slurm node (each one task of ``cpus_per_node / tasks_per_node`` CPUs):
    1 on a cluster; 2 or more to split a large node, or to test on one machine."""
    warning: int = 180
    """Seconds before the time limit at which Slurm signals the job to stop and requeue.
    Slurm sends it up to a minute early and kills up to a minute late, and stopping takes
    seconds, so anything from 60 s on is enough."""
    physics: tuple[str, ...] = ()
    """The fingerprints the work needs: a node of other physics does not join."""
    partition: str | None = None
    account: str | None = None
    memory: str | None = None
    """``sbatch --mem`` (per node), e.g. ``64G``; None: the partition's default."""
    object_store_mb: int = 512
    """Ray's object store per Ray node: robots travel as small objects, and Ray's default
    (a third of the memory, per node) would overcommit a node shared by several."""
    extra: tuple[str, ...] = ()
    """More ``#SBATCH`` options, each ``--name`` or ``--name=value`` (``--qos=long``)."""
    concurrent_runs: int | None = None
    """Runs driven at once; None: auto, sized from the allocation's CPUs."""

    def __post_init__(self) -> None:
        if self.study is not None:
            _require("--study", self.study, 1)
        _require("--nodes", self.nodes, 1)
        _require("--cpus-per-node", self.cpus_per_node, 1)
        _require("--tasks-per-node", self.tasks_per_node, 1)
        _require("--object-store-mb", self.object_store_mb, 80)
        if self.concurrent_runs is not None:
            _require("--concurrent-runs", self.concurrent_runs, 1)
        if self.cpus_per_node % self.tasks_per_node:
            raise SlurmError(
                f"--tasks-per-node {self.tasks_per_node}: must divide --cpus-per-node "
                f"{self.cpus_per_node} (each Ray node gets the same CPUs)"
            )
        _require("--warning", self.warning, 30)
        if self.time_limit < 2 * self.warning:
            raise SlurmError(
                f"--time {format_time_limit(self.time_limit)}: shorter than twice --warning "
                f"({self.warning} s); a job would be told to stop before it has started"
            )
        for fingerprint in self.physics:
            if not _FINGERPRINT.match(fingerprint):
                raise SlurmError(f"physics {fingerprint!r}: not a physics fingerprint")
        if self.memory is not None and not _MEMORY.match(self.memory):
            raise SlurmError(f"--mem {self.memory!r}: Slurm's form, a number and K, M, G or T")
        for name, value in (("--partition", self.partition), ("--account", self.account)):
            if value is not None and not re.fullmatch(r"[\w.,-]+", value):
                raise SlurmError(f"{name} {value!r}: letters, digits, '.', ',', '_' and '-'")
        for option in self.extra:
            if not re.fullmatch(r"--[a-z][a-z-]*(=\S+)?", option):
                raise SlurmError(
                    f"--sbatch-option {option!r}: one sbatch option, --name or --name=value"
                )
        if not self.python.is_absolute() or not self.script.is_absolute():
            raise SlurmError("python and script: absolute paths (every node must find them)")

    @property
    def name(self) -> str:
        return f"robofarm-study-{self.study}" if self.study is not None else "robofarm-queued"

    @property
    def cpus(self) -> int:
        return self.nodes * self.cpus_per_node

    @property
    def cpus_per_task(self) -> int:
        return self.cpus_per_node // self.tasks_per_node

    @property
    def log(self) -> Path:
        """The job's log, one per submission (``%j``), appended to across its requeues."""
        return self.script.with_name(f"{self.name}-%j.log")

    def text(self, *, written_by: str) -> str:
        """The batch script. ``written_by`` is the command line that wrote it (a comment)."""
        q = shlex.quote
        target = f"--study {self.study}" if self.study is not None else "--queued"
        physics = "".join(f" --physics {p}" for p in self.physics)
        concurrent = f" --concurrent-runs {self.concurrent_runs}" if self.concurrent_runs else ""
        directives = [
            f"--job-name={self.name}",
            f"--nodes={self.nodes}",
            f"--ntasks-per-node={self.tasks_per_node}",
            f"--cpus-per-task={self.cpus_per_task}",
            f"--time={format_time_limit(self.time_limit)}",
            f"--signal=B:USR1@{self.warning}",
            "--requeue",
            "--open-mode=append",
            f"--output={self.log}",
        ]
        if self.partition:
            directives.append(f"--partition={self.partition}")
        if self.account:
            directives.append(f"--account={self.account}")
        if self.memory:
            directives.append(f"--mem={self.memory}")
        directives += self.extra
        sbatch = "\n".join(f"#SBATCH {line}" for line in directives)
        object_store = self.object_store_mb * 1024 * 1024
        work = f"study {self.study}" if self.study is not None else "every queued run and job"
        return f"""#!/bin/bash
# robofarm's batch script for {work}.
# Written by: {written_by}
# Each job starts a Ray head and workers as srun steps, drives the work with
# `robofarm slurm-drive`, and when Slurm signals the time limit (USR1) stops it as SIGTERM
# stops a coordinator (leases released, nothing lost) and requeues itself, until the work
# is done. scancel stops it the same way, without requeueing. docs/hpc.md says more.
{sbatch}
set -u
PYTHON={q(str(self.python))}
SCRIPT={q(str(self.script))}
export ROBOFARM_DATABASE_URL={q(self.database_url)}
say() {{ echo "robofarm slurm: $(date -u +%FT%TZ) $*"; }}

# A token of this job's own, in the environment srun passes to every step.
RAY_AUTH_TOKEN="$("$PYTHON" -m robofarm node token)" || exit 1
export RAY_AUTH_TOKEN
unset RAY_AUTH_TOKEN_PATH RAY_ADDRESS
head_host=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
head_ip=$("$PYTHON" -m robofarm node ip) || exit 1
port=$((20000 + SLURM_JOB_ID % 20000))
say "job $SLURM_JOB_ID (restart ${{SLURM_RESTART_COUNT:-0}}): $SLURM_NTASKS Ray nodes of" \\
    "$SLURM_CPUS_PER_TASK CPUs on $SLURM_JOB_NODELIST, head $head_ip:$port"

node=(--num-cpus "$SLURM_CPUS_PER_TASK" --object-store-memory {object_store}{physics})
srun --nodes=1 --ntasks=1 --nodelist="$head_host" --exact --cpus-per-task="$SLURM_CPUS_PER_TASK" \\
    "$PYTHON" -m robofarm node head --port "$port" --node-ip-address "$head_ip" \\
    --temp-dir "/tmp/robofarm-ray-$SLURM_JOB_ID" "${{node[@]}}" &
if [ "$SLURM_NTASKS" -gt 1 ]; then
    srun --ntasks=$((SLURM_NTASKS - 1)) --exact --cpus-per-task="$SLURM_CPUS_PER_TASK" \\
        "$PYTHON" -m robofarm node worker --address "$head_ip:$port" "${{node[@]}}" &
fi

warned=0
"$PYTHON" -m robofarm slurm-drive {target} --ray-address "$head_ip:$port" \\
    --nodes "$SLURM_NTASKS"{concurrent} &
drive=$!
trap 'warned=1; say "the time limit is near: stopping"; kill -TERM "$drive" 2>/dev/null' USR1
trap 'say "SIGTERM: stopping"; kill -TERM "$drive" 2>/dev/null' TERM
wait "$drive"
status=$?
while kill -0 "$drive" 2>/dev/null; do  # a trap ended the wait, not the coordinator
    wait "$drive"
    status=$?
done
if [ "$status" -eq {REQUEUE} ]; then
    if [ "$warned" -eq 1 ]; then
        say "requeueing job $SLURM_JOB_ID for the work left"
        scontrol requeue "$SLURM_JOB_ID" \\
            || sbatch --dependency=afterany:"$SLURM_JOB_ID" "$SCRIPT"
        exit 0
    fi
    say "stopped with work left, not requeued (cancelled?): submit $SCRIPT again to go on"
fi
exit "$status"
"""


def sbatch_command() -> str:
    """Where ``sbatch`` is, or a ``SlurmError`` saying where to run instead."""
    sbatch = shutil.which("sbatch")
    if sbatch is None:
        raise SlurmError(
            "--submit: no sbatch here; run robofarm slurm on the cluster's login node, or "
            "write the script (without --submit) and submit it there"
        )
    return sbatch


def submit(script: Path) -> str:
    """Submit ``script`` with ``sbatch``; the job's id."""
    sbatch = sbatch_command()
    done = subprocess.run(
        [sbatch, "--parsable", str(script)], capture_output=True, text=True, timeout=60
    )
    if done.returncode != 0:
        reason = (done.stderr.strip().splitlines() or ["no reason given"])[-1]
        raise SlurmError(f"--submit: sbatch refused {script}: {reason}")
    return done.stdout.strip().split(";")[0]


def sbatch_lines(script: str) -> Sequence[str]:
    """The ``#SBATCH`` directives of a script, in order (what Slurm reads of it)."""
    prefix = "#SBATCH "
    return [line.removeprefix(prefix) for line in script.splitlines() if line.startswith(prefix)]
