"""Node reservations: exclusivity, FIFO hand-over, cancel, deadlock cycles."""

import pytest
import simpy

from agvfleet.traffic import Traffic


@pytest.fixture
def env() -> simpy.Environment:
    return simpy.Environment()


@pytest.fixture
def traffic(env) -> Traffic:
    return Traffic(env)


def test_free_node_is_granted_at_once_and_held(traffic):
    assert traffic.acquire("A", "n1") is None
    assert traffic.holder["n1"] == "A"
    assert traffic.acquire("A", "n1") is None  # re-asking for one's own node is free
    assert traffic.conflicts == 0


def test_held_node_queues_fifo_and_counts_conflicts(env, traffic):
    traffic.acquire("A", "n1")
    wait_b = traffic.acquire("B", "n1")
    wait_c = traffic.acquire("C", "n1")
    assert traffic.conflicts == 2
    traffic.release("A", "n1")
    env.run()
    assert wait_b.triggered and not wait_c.triggered
    assert traffic.holder["n1"] == "B"
    traffic.release("B", "n1")
    env.run()
    assert traffic.holder["n1"] == "C"


def test_release_by_non_holder_is_ignored(traffic):
    traffic.acquire("A", "n1")
    traffic.release("B", "n1")
    assert traffic.holder["n1"] == "A"


def test_cancel_withdraws_a_request(traffic):
    traffic.acquire("A", "n1")
    traffic.acquire("B", "n1")
    traffic.cancel("B", "n1")
    assert "B" not in traffic.waiting_for
    traffic.release("A", "n1")
    assert traffic.is_free("n1")


def test_on_blocked_callback_names_holder_and_requester(env):
    seen = []
    traffic = Traffic(env, on_blocked=lambda holder, node, requester: seen.append((holder, node, requester)))
    traffic.acquire("A", "n1")
    traffic.acquire("B", "n1")
    assert seen == [("A", "n1", "B")]


def test_two_agvs_swapping_nodes_is_a_deadlock(traffic):
    traffic.acquire("A", "n1")
    traffic.acquire("B", "n2")
    traffic.acquire("A", "n2")
    assert traffic.cycle_from("A") is None  # B is not waiting yet
    traffic.acquire("B", "n1")
    assert traffic.cycle_from("B") == ["B", "A"]
    traffic.record_deadlock(traffic.cycle_from("B"))
    assert traffic.deadlocks == [(0, ("B", "A"))]


def test_three_cycle_and_chain_without_cycle(traffic):
    for agv, node in (("A", "n1"), ("B", "n2"), ("C", "n3")):
        traffic.acquire(agv, node)
    traffic.acquire("A", "n2")
    traffic.acquire("B", "n3")
    assert traffic.cycle_from("B") is None
    traffic.acquire("C", "n1")
    assert set(traffic.cycle_from("C")) == {"A", "B", "C"}
