"""CpuSlots: one budget of tasks in flight for every run a process drives."""

from __future__ import annotations

import threading

from hypothesis import given
from hypothesis import strategies as st

from robofarm.coordinator.dispatch import CpuSlots


def test_take_grants_only_free_slots_and_give_returns_them() -> None:
    slots = CpuSlots(capacity=lambda: 4)
    assert slots.take(3) == 3
    assert slots.take(3) == 1
    assert slots.take(1) == 0
    slots.give(2)
    assert slots.take(5) == 2
    assert slots.used == 4


def test_capacity_is_asked_again_so_joining_and_leaving_nodes_count() -> None:
    cpus = [2]
    slots = CpuSlots(capacity=lambda: cpus[0])
    assert slots.take(10) == 2
    cpus[0] = 5  # a node joined
    assert slots.take(10) == 3
    cpus[0] = 1  # nodes left: nothing new until enough tasks have returned
    slots.give(4)
    assert slots.take(1) == 0  # 1 still in flight on the 1 CPU left
    slots.give(1)
    assert slots.take(2) == 1


def test_wait_wakes_when_another_run_gives_a_slot_back() -> None:
    slots = CpuSlots(capacity=lambda: 1)
    assert slots.take(1) == 1
    woke = threading.Event()

    def waiter() -> None:
        slots.wait(30.0)
        woke.set()

    thread = threading.Thread(target=waiter)
    thread.start()
    slots.give(1)
    thread.join(10.0)
    assert woke.is_set()


@given(st.integers(1, 16), st.lists(st.tuples(st.booleans(), st.integers(0, 8)), max_size=60))
def test_never_more_in_flight_than_capacity(capacity: int, steps: list[tuple[bool, int]]) -> None:
    slots = CpuSlots(capacity=lambda: capacity)
    held = 0
    for taking, n in steps:
        if taking:
            held += slots.take(n)
        else:
            back = min(n, held)
            slots.give(back)
            held -= back
        assert 0 <= slots.used == held <= capacity
