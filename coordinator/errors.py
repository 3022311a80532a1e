"""Errors a coordinator reports to its caller (the CLI turns them into one line, exit 1)."""


class LeaseError(RuntimeError):
    """Another coordinator holds this run, took it over, or the run cannot be driven."""


class RunCancelled(LeaseError):
    """The run was cancelled while this coordinator drove it; its tasks were cancelled."""


class FarmError(RuntimeError):
    """The Ray cluster cannot be joined (unreachable, or it refused our token)."""
