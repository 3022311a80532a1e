"""``robofarm config show``: a run preset's whole config, each key with what it means, so
that ``--set KEY=VALUE`` can be written without reading the source."""

from __future__ import annotations

import argparse
from typing import Any

from robofarm.cli.common import Subparsers, add_commands, print_json


def _flat(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"mutation": {"sigma": 0.1}}`` as ``{"mutation.sigma": 0.1}``: the keys ``--set`` takes."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def cmd_config_show(args: argparse.Namespace) -> int:
    import json

    from robofarm.coordinator.config import config_keys, preset_config

    config = preset_config(args.preset).model_dump(mode="json")
    meanings = config_keys()
    values = _flat(config)
    if args.json:
        print_json(
            {
                "preset": args.preset,
                "config": config,
                "keys": {
                    key: {"value": values[key], "description": meanings[key]} for key in meanings
                },
            }
        )
        return 0
    shown = {key: json.dumps(values[key]) for key in meanings}
    width = max(len(key) for key in meanings)
    value_width = max(len(value) for value in shown.values())
    print(f"preset {args.preset}: `robofarm run --preset {args.preset} --set KEY=VALUE` sets a key")
    for key, meaning in meanings.items():
        print(f"{key:<{width}}  {shown[key]:<{value_width}}  {meaning}")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``config show``."""
    from robofarm.coordinator.run_presets import PRESET_OVERRIDES

    group = sub.add_parser(
        "config",
        help="run configs: what a preset sets and what each key means",
        description="Run configs: what a preset sets and what each key means.",
    )
    commands = add_commands(group)
    show = commands.add_parser(
        "show", help="a preset's whole config, every key with its value and meaning"
    )
    show.add_argument("preset", choices=list(PRESET_OVERRIDES), help="the run preset")
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=cmd_config_show)
