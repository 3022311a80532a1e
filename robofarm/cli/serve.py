"""``robofarm serve``: the REST API under uvicorn, with a coordinator beside it."""

from __future__ import annotations

import argparse

from robofarm.cli.common import Subparsers, add_db, add_farm, add_polling, positive_int


def cmd_serve(args: argparse.Namespace) -> int:
    from pathlib import Path

    from robofarm.api.serve import api_token, auth_reads_from_env, serve

    token_file = Path(args.token_file) if args.token_file is not None else None
    return serve(
        token=api_token(token_file),
        auth_reads=args.auth_reads or auth_reads_from_env(),
        host=args.host,
        port=args.port,
        database_url=args.db,
        local=args.local,
        ray_address=args.ray_address,
        coordinator=not args.no_coordinator,
        poll_seconds=args.poll,
        lease_ttl=args.lease_ttl,
        concurrent_runs=args.concurrent_runs,
    )


def add_parsers(sub: Subparsers) -> None:
    """``serve``."""
    srv = sub.add_parser(
        "serve", help="the REST API (uvicorn), with a coordinator driving the runs it queues"
    )
    srv.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default %(default)s; 0.0.0.0: every interface)",
    )
    srv.add_argument("--port", type=positive_int, default=8000, help="TCP port (default 8000)")
    add_db(srv)
    add_farm(srv, json_summary=False)
    srv.add_argument("--no-coordinator", action="store_true", help="only the API: runs stay queued")
    srv.add_argument(
        "--token-file",
        metavar="PATH",
        help="file holding the API token (else $ROBOFARM_API_TOKEN or "
        "$ROBOFARM_API_TOKEN_FILE); required off loopback; changes need it as a bearer token",
    )
    srv.add_argument(
        "--auth-reads",
        action="store_true",
        help="reads need the token too (or ROBOFARM_API_AUTH_READS=1)",
    )
    add_polling(srv)
    srv.set_defaults(func=cmd_serve)
