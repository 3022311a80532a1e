"""A real single-host Slurm cluster for the tests: Debian's slurm-wlm and munge, the daemons
started by hand (apt's policy starts none) with a configuration of the tests' own.

Where a Slurm already answers (``sinfo`` with an idle node), the tests use it as it is;
otherwise ``start`` writes ``slurm.conf`` into a directory of its own, starts munged (if
none runs), slurmctld and slurmd, and ``stop`` ends what it started. The configuration is
the one docs/hpc.md gives for trying robofarm on one machine: the node's own CPUs and
memory (``slurmd -C``), cgroup process tracking (so a job's every process is found and
reaped), and short scheduling intervals so that a requeued job restarts in about 15 s.
"""

from __future__ import annotations

import contextlib
import getpass
import os
import shutil
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

MUNGE_SOCKET = Path("/run/munge/munge.socket.2")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def installed() -> str | None:
    """None if the daemons and clients are here, else what is missing."""
    missing = [
        name
        for name in ("munged", "slurmctld", "slurmd", "sbatch", "scontrol", "squeue")
        if shutil.which(name) is None and not Path("/usr/sbin", name).exists()
    ]
    return ", ".join(missing) or None


def _node_line() -> str:
    """``NodeName=... CPUs=... RealMemory=...`` as slurmd sees this machine."""
    out = subprocess.run(["slurmd", "-C"], capture_output=True, text=True, timeout=30, check=True)
    first = out.stdout.splitlines()[0].split()
    keep = ("NodeName", "CPUs", "Boards", "SocketsPerBoard", "CoresPerSocket", "ThreadsPerCore")
    words = [w for w in first if w.split("=")[0] in keep]
    memory = next(int(w.split("=")[1]) for w in first if w.startswith("RealMemory="))
    # Some memory left for the machine itself; Slurm refuses a node that has less than it says.
    return " ".join([*words, f"RealMemory={max(1000, memory - 1024)}"])


@dataclass
class SlurmCluster:
    """A Slurm the tests submit to: ``env`` carries its ``SLURM_CONF`` (None: the system's)."""

    workdir: Path
    conf: Path | None = None
    started: list[subprocess.Popen[bytes] | int] = field(default_factory=list)

    @property
    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        if self.conf is not None:
            env["SLURM_CONF"] = str(self.conf)
        return env

    def run(self, *argv: str, check: bool = True, timeout: float = 60) -> str:
        out = subprocess.run(
            list(argv), capture_output=True, text=True, env=self.env, timeout=timeout
        )
        if check and out.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)}: {out.stderr.strip()}")
        return out.stdout

    def answers(self) -> bool:
        """Whether a node of this Slurm is idle (or mixed) now."""
        try:
            states = self.run("sinfo", "--noheader", "--format=%t", check=False, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return False
        return any(s.strip() in ("idle", "mix") for s in states.splitlines())

    def start(self) -> None:
        """Write the configuration and start the daemons; raise if the node is not idle soon."""
        state = self.workdir / "state"
        spool = self.workdir / "spool"
        for path in (state, spool):
            path.mkdir(parents=True, exist_ok=True)
        host = socket.gethostname().split(".")[0]
        self.conf = self.workdir / "slurm.conf"
        self.conf.write_text(
            "\n".join(
                [
                    "ClusterName=robofarmtest",
                    f"SlurmctldHost={host}",
                    "SlurmUser=root",
                    "SlurmdUser=root",
                    f"SlurmctldPort={_free_port()}",
                    f"SlurmdPort={_free_port()}",
                    f"StateSaveLocation={state}",
                    f"SlurmdSpoolDir={spool}",
                    f"SlurmctldPidFile={self.workdir / 'slurmctld.pid'}",
                    f"SlurmdPidFile={self.workdir / 'slurmd.pid'}",
                    f"SlurmctldLogFile={self.workdir / 'slurmctld.log'}",
                    f"SlurmdLogFile={self.workdir / 'slurmd.log'}",
                    "AuthType=auth/munge",
                    "AuthInfo=cred_expire=10",
                    "SelectType=select/cons_tres",
                    "SelectTypeParameters=CR_Core_Memory",
                    "ProctrackType=proctrack/cgroup",
                    "TaskPlugin=task/cgroup",
                    "MailProg=/bin/true",
                    "SchedulerParameters=bf_interval=5,sched_interval=5",
                    "ReturnToService=2",
                    # Seconds from SIGTERM to SIGKILL for a job's processes, as most
                    # clusters set it (30-60): a stop must be done by then.
                    "KillWait=30",
                    f"{_node_line()} State=UNKNOWN",
                    f"PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP",
                    "",
                ]
            )
        )
        (self.workdir / "cgroup.conf").write_text("CgroupPlugin=autodetect\nConstrainCores=yes\n")
        if not self._munge_answers():
            MUNGE_SOCKET.parent.mkdir(parents=True, exist_ok=True)
            shutil.chown(MUNGE_SOCKET.parent, "munge", "munge")
            subprocess.run(
                ["runuser", "-u", "munge", "--", "/usr/sbin/munged"], check=True, timeout=30
            )
            self.started.append(int(Path("/run/munge/munged.pid").read_text().split()[0]))
        for daemon in ("slurmctld", "slurmd"):
            self.started.append(
                subprocess.Popen(
                    [f"/usr/sbin/{daemon}", "-D", "-f", str(self.conf)],
                    stdout=subprocess.DEVNULL,
                    stderr=(self.workdir / f"{daemon}.out").open("wb"),
                    env=self.env,
                )
            )
        deadline = time.monotonic() + 60
        while not self.answers():
            if time.monotonic() > deadline:
                raise RuntimeError(f"slurm: no idle node after 60 s; see {self.workdir}")
            time.sleep(1)

    def _munge_answers(self) -> bool:
        if not MUNGE_SOCKET.exists():
            return False
        credential = subprocess.run(["munge", "-n"], capture_output=True, timeout=10)
        if credential.returncode != 0:
            return False
        decoded = subprocess.run(
            ["unmunge"], input=credential.stdout, capture_output=True, timeout=10
        )
        return decoded.returncode == 0

    def stop(self) -> None:
        """End the jobs left and the daemons ``start`` started (slurmd first, then
        slurmctld, then munged): a job's processes outlive the daemons otherwise."""
        if not self.started:
            return
        self.run("scancel", f"--user={getpass.getuser()}", check=False)
        deadline = time.monotonic() + 90
        while self.run("squeue", "--noheader", check=False).strip():
            if time.monotonic() > deadline:
                break
            time.sleep(2)
        for daemon in reversed(self.started):
            if isinstance(daemon, int):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(daemon, signal.SIGTERM)
                continue
            daemon.terminate()
            try:
                daemon.wait(timeout=30)
            except subprocess.TimeoutExpired:
                daemon.kill()
                daemon.wait()
        self.started.clear()

    # What a test asks of a job.

    def job_state(self, job_id: str) -> tuple[str, int]:
        """The job's state (``PENDING``, ``RUNNING``, ``COMPLETED``...) and restart count,
        from ``scontrol show job`` (this cluster keeps no accounting)."""
        out = self.run("scontrol", "show", "job", "--oneliner", job_id, check=False)
        fields = dict(w.split("=", 1) for w in out.split() if "=" in w)
        return fields.get("JobState", "GONE"), int(fields.get("Restarts", "0"))

    def wait_until_ended(self, job_id: str, timeout: float) -> tuple[str, float]:
        """Until the job has ended (and its every step); its last state and the time taken."""
        start = time.monotonic()
        while True:
            state, _ = self.job_state(job_id)
            if state in ("COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "GONE"):
                return state, time.monotonic() - start
            if time.monotonic() - start > timeout:
                raise TimeoutError(f"job {job_id} still {state} after {timeout:g} s")
            time.sleep(2)
