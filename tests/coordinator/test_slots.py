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


def test_guesses_get_only_slots_no_run_waits_for_and_give_them_back_first() -> None:
    slots = CpuSlots(capacity=lambda: 4)
    assert slots.take(2) == 2
    assert slots.take_spare(5) == 2  # the two free slots
    assert slots.reclaim(2) == 0  # nobody is short yet
    assert slots.take(3) == 0  # a run's robots are short of 3 while guesses hold 2
    assert slots.take_spare(1) == 0  # no new guesses while robots wait
    assert slots.reclaim(2) == 2  # the guesses' dispatcher is asked for both
    slots.give_spare(2)
    assert slots.take(3) == 2
    assert slots.take_spare(1) == 0  # the farm is full
    slots.give(4)
    assert slots.take_spare(1) == 1  # and guesses may come back once slots are free


def test_a_right_guess_keeps_its_slot_as_a_runs_own() -> None:
    slots = CpuSlots(capacity=lambda: 2)
    assert slots.take_spare(2) == 2
    slots.adopt_spare(1)  # now a robot of the run's own generation
    assert slots.take(1) == 0
    assert slots.reclaim(5) == 1  # only the one slot still a guess's
    slots.give_spare(1)
    assert slots.used == 1


def test_a_claim_on_guesses_ends_with_the_guesses_or_once_the_run_is_served() -> None:
    slots = CpuSlots(capacity=lambda: 2)
    assert slots.take_spare(2) == 2
    assert slots.take(1) == 0  # short of 1: the guesses are asked for it
    slots.give_spare(2)  # they ended by themselves (a new generation discarded them)
    assert slots.take_spare(1) == 1  # the claim went with them: guesses may come back
    assert slots.take(2) == 1  # short again, the one guess is asked for
    slots.give(1)
    assert slots.take(1) == 1  # served in full: the claim is dropped
    assert slots.reclaim(1) == 0


def test_a_slow_answer_about_the_farm_keeps_no_other_run_from_giving_back() -> None:
    """While one run asks how many CPUs the farm has and the farm is slow to answer (its
    head going down), another run can still give its slots back and stop."""
    import time

    answered = threading.Event()

    def slow_capacity() -> int:
        answered.wait(5)
        return 4

    slots = CpuSlots(capacity=lambda: 4)
    assert slots.take(2) == 2
    slots._capacity = slow_capacity  # the farm stops answering promptly
    asking = threading.Thread(target=slots.take, args=(1,))
    asking.start()
    time.sleep(0.2)  # the other run is now waiting for the farm's answer
    started = time.monotonic()
    slots.give(2)
    gave_in = time.monotonic() - started
    answered.set()
    asking.join()
    assert gave_in < 1.0  # not the 5 s the answer took
    assert slots.used == 1
