"""Errors a coordinator reports to its caller (the CLI turns them into one line, exit 1)."""


class LeaseError(RuntimeError):
    """Another coordinator holds this run, took it over, or the run cannot be driven."""


class RunCancelled(LeaseError):
    """The run was cancelled while this coordinator drove it; its tasks were cancelled."""


class CoordinatorStopped(LeaseError):
    """The coordinator was asked to stop (its ``stop`` event was set) while driving this run;
    the run keeps its status and, its lease released, can be resumed by any coordinator."""


class RunFailed(LeaseError):
    """The run cannot be driven: its stored config or genomes do not read back, or not
    one robot of a generation could be built. It is marked ``failed`` with this reason,
    so that it is never claimed again and the coordinator goes on with the other runs."""


class FarmError(RuntimeError):
    """The Ray cluster cannot be joined (unreachable, or it refused our token)."""


class OtherPhysics(LeaseError):
    """The run was recorded under another physics than the one that would evaluate it here
    (``worker.stack``): nothing is evaluated, the run stays as it was."""
