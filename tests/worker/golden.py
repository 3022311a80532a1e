"""The golden values: generation 0 of the README's quick run, robot by robot, under the
locked stack. ``tests/worker/test_golden.py`` compares them bit for bit, so that a lock
refresh (or a code change) that changes a trial's numbers is never silent.

Refresh them, once the change of physics is meant, with::

    .venv/bin/python -m tests.worker.golden --write
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from robofarm import robot
from robofarm.coordinator.evolution import Evolution
from robofarm.coordinator.launch import make_config
from robofarm.coordinator.runner import task_request
from robofarm.worker.stack import current
from robofarm.worker.task import run_task

GOLDEN = Path(__file__).with_name("golden_quick.json")


def compute() -> dict[str, Any]:
    config = make_config(preset="quick", config_file=None, sets=[], seed=None)
    evolution = Evolution(config=config)
    fitness = {}
    for index, individual in enumerate(evolution.initial_population()):
        genome = robot.dumps(individual.genome)
        request = task_request(config, evolution, 0, index, individual.robot_id, genome)
        fitness[str(individual.robot_id)] = run_task(request).fitness
    stack = current(native_filter=False)
    return {
        "what": "generation 0 of `robofarm run --preset quick`: fitness by robot id",
        "stack": {"fingerprint": stack.fingerprint, **stack.physics_parts()},
        "fitness": fitness,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"store them in {GOLDEN.name}")
    values = compute()
    text = json.dumps(values, indent=2) + "\n"
    if parser.parse_args().write:
        GOLDEN.write_text(text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
