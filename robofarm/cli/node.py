"""``robofarm node``: start this machine's part of a farm, or make its token."""

from __future__ import annotations

import argparse
import os
import sys

from robofarm.cli.common import Subparsers, UsageError, add_db, concurrent_runs, positive_int


def fingerprint(text: str) -> str:
    """A physics fingerprint as ``worker.stack`` writes them: 16 lowercase hex digits."""
    if len(text) != 16 or any(c not in "0123456789abcdef" for c in text):
        raise argparse.ArgumentTypeError(
            f"{text!r}: a physics fingerprint is 16 hex digits (robofarm runs --json shows them)"
        )
    return text


def cmd_node(args: argparse.Namespace) -> int:
    from pathlib import Path

    from robofarm.coordinator import node
    from robofarm.coordinator.rayenv import shell_exports

    if args.role == "token":
        if args.out is None:
            print(node.new_token())
        else:
            node.write_token(Path(args.out))
            sys.stderr.write(f"wrote a new token to {args.out}; give every node and client it\n")
        return 0
    if args.role == "env":
        print(shell_exports())
        return 0
    if args.role == "ip":
        print(node.this_node_ip())
        return 0
    serve_argv: list[str] | None = None
    runs: int | None = args.concurrent_runs
    if args.serve:
        if args.role != "head":
            raise UsageError("--serve: only the head runs the API and the coordinator")
        serve_argv = [sys.executable, "-m", "robofarm", "serve", "--host", args.api_host]
        serve_argv += ["--port", str(args.api_port)]
        serve_argv += ["--concurrent-runs", "auto" if runs is None else str(runs)]
        if args.db:
            serve_argv += ["--db", args.db]
    return node.run_node(
        head=args.role == "head",
        address=args.address or os.environ.get("RAY_ADDRESS"),
        port=args.port,
        num_cpus=args.num_cpus,
        node_ip_address=args.node_ip_address,
        temp_dir=args.temp_dir,
        serve_argv=serve_argv,
        object_store_memory=args.object_store_memory,
        physics=tuple(args.physics or ()),
    )


def add_parsers(sub: Subparsers) -> None:
    """``node``."""
    node = sub.add_parser(
        "node",
        help="start this machine's part of a farm (ray start with token auth), or make a token",
    )
    node.add_argument(
        "role",
        choices=["head", "worker", "token", "env", "ip"],
        help="head: Ray head (and --serve: API + coordinator); worker: join --address; "
        "token: a new cluster token; env: the Ray settings robofarm uses, as export lines; "
        "ip: the address other nodes reach this machine at",
    )
    node.add_argument("--address", help="worker: the head's HOST:PORT (default $RAY_ADDRESS)")
    node.add_argument(
        "--port", type=positive_int, default=6379, help="head: GCS port (default %(default)s)"
    )
    node.add_argument("--num-cpus", type=positive_int, help="CPUs this node offers (all)")
    node.add_argument("--node-ip-address", help="the IP other nodes reach this one at")
    node.add_argument("--temp-dir", help="Ray's session and log directory")
    node.add_argument(
        "--object-store-memory",
        type=positive_int,
        metavar="BYTES",
        help="Ray's object store of this node (default: Ray's, about a third of the memory; "
        "give it where several nodes share a machine or an allocation)",
    )
    node.add_argument(
        "--physics",
        action="append",
        type=fingerprint,
        metavar="FINGERPRINT",
        help="the physics the work needs (repeatable): a worker of other physics does not "
        "join, a head of other physics offers no CPUs; each says why (robofarm slurm)",
    )
    node.add_argument("--serve", action="store_true", help="head: also run `robofarm serve`")
    node.add_argument(
        "--api-host", default="127.0.0.1", help="--serve: API bind address (default %(default)s)"
    )
    node.add_argument(
        "--api-port",
        type=positive_int,
        default=8000,
        help="--serve: API port (default %(default)s)",
    )
    node.add_argument(
        "--concurrent-runs",
        type=concurrent_runs,
        default=None,
        metavar="auto|N",
        help="--serve: runs driven at once (default auto)",
    )
    node.add_argument("--out", help="token: write it to this new file (mode 0600)")
    add_db(node)
    node.set_defaults(func=cmd_node)
