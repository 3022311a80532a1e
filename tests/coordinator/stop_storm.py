"""Stop a run's tasks just as they complete, over and over: run as a script, its own
process, since the race it looks for (``coordinator.stops``) aborts the whole driver.

``python -m tests.coordinator.stop_storm SECONDS`` prints how many tasks it stopped."""

from __future__ import annotations

import sys
import threading
import time

from robofarm.coordinator.dispatch import RayDispatcher
from robofarm.worker.task import TaskRequest

HINGELESS = '{"format": "robofarm.genome/1", "core": {}}'
"""Nothing to simulate: a task ends within milliseconds, so completions meet the stops."""


def main(seconds: float) -> int:
    dispatcher = RayDispatcher(num_cpus=2, in_flight_per_cpu=2)
    stopped = 0
    try:
        deadline = time.monotonic() + seconds
        robot_id = 0
        while time.monotonic() < deadline:
            requests = [
                TaskRequest(
                    robot_id=robot_id + k,
                    genome=HINGELESS,
                    physics="fast",
                    duration=0.5,
                    learning_budget=1,
                    seed=k,
                )
                for k in range(4)
            ]
            robot_id += len(requests)
            stop = threading.Event()
            for _ in dispatcher.run(requests, stop=stop):
                stop.set()  # the rest are stopped as they complete
            stopped += len(requests) - 1
    finally:
        dispatcher.close()
    print(f"stopped {stopped} tasks")
    return 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1])))
