"""The transfer node's sim pool (nodes/sim_pool.py) against stand-in clients: no DDS, no MJX.

A batched call is split over the members, a member that goes silent mid-call costs that call
one retry of its chunk (and none of the next calls), a refused request is not retried, a
restarted member is used again.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
import pytest

from ros_difftransfer.nodes import sim_pool
from ros_difftransfer.nodes.peers import PeerError
from ros_difftransfer.nodes.sim_pool import SimPool


@dataclass
class Reply:
    status: int
    value: list
    message: str = ""


@dataclass
class Request:
    value: list


@dataclass
class FakeClient:
    """A service client whose server answers `value * 2` after `delay` s, or never (`silent`)."""

    name: str
    delay: float = 0.01
    silent: bool = False
    refuse: bool = False
    ready: bool = True
    seen: list = field(default_factory=list)

    @property
    def srv_name(self) -> str:
        return self.name

    def service_is_ready(self) -> bool:
        return self.ready

    def wait_for_service(self, timeout_sec: float) -> bool:
        return self.ready

    def call_async(self, request: Request) -> Future:
        self.seen.append(request.value)
        future: Future = Future()
        if self.refuse:
            future.set_result(Reply(2, [], "bad request"))
        elif not self.silent:

            def answer() -> None:
                if not future.cancelled():
                    future.set_result(Reply(0, [2 * v for v in request.value]))

            threading.Timer(self.delay, answer).start()
        return future

    def remove_pending_request(self, future: Future) -> None:
        future.cancel()


@pytest.fixture
def pool(monkeypatch):
    monkeypatch.setattr(sim_pool, "RETRY_MIN_S", 0.2)
    clients: dict[tuple[str, str], FakeClient] = {}

    def make(kind: str, name: str) -> FakeClient:
        clients[(kind, name)] = FakeClient(f"{name}/{kind}")
        return clients[(kind, name)]

    p = SimPool(["/a", "/b"], make, timeout_s=20.0, wait_s=1.0)
    p.fake = clients  # type: ignore[attr-defined]
    return p


def _call(pool: SimPool, values: list[list[int]]) -> list[list[int]]:
    return [r.value for r in pool.call("rollout_grad", [Request(v) for v in values], len(values[0]))]


def test_a_batched_call_is_split_over_the_members(pool) -> None:
    assert _call(pool, [[1], [2]]) == [[2], [4]]
    a, b = pool.fake[("rollout_grad", "/a")], pool.fake[("rollout_grad", "/b")]
    assert len(a.seen) == 1 and len(b.seen) == 1
    assert pool.retries == 0 and pool.chunks_by_node == {"/a": 1, "/b": 1}


def test_a_member_that_goes_silent_costs_one_retry_of_its_chunk(pool) -> None:
    b = pool.fake[("rollout_grad", "/b")]
    _call(pool, [[1], [2]])
    b.silent = True  # killed mid-run: its service still looks up, it never answers
    assert _call(pool, [[3], [4]]) == [[6], [8]]
    assert pool.retries == 1 and pool.members[1].suspect
    # the next calls do not wait for it: every chunk goes to the member that answers
    seen = len(b.seen)
    assert _call(pool, [[5], [6]]) == [[10], [12]]
    assert pool.retries == 1 and len(b.seen) == seen
    # restarted (its services go away and come back): used again
    b.silent, b.ready = False, False
    assert _call(pool, [[7], [8]]) == [[14], [16]]
    b.ready = True
    assert _call(pool, [[9], [10]]) == [[18], [20]]
    assert len(b.seen) == seen + 1 and not pool.members[1].suspect


def test_a_lone_chunk_to_a_silent_member_is_retried_after_the_usual_time(pool) -> None:
    b = pool.fake[("rollout_grad", "/b")]
    for _ in range(3):
        _call(pool, [[1]])  # history: this call takes about 10 ms
    b.silent = True
    for _ in range(2):  # one of them lands on /b
        assert _call(pool, [[2]]) == [[4]]
    assert pool.retries == 1


def test_a_refused_request_is_not_retried(pool) -> None:
    pool.fake[("rollout_grad", "/a")].refuse = True
    with pytest.raises(PeerError, match="refused rollout_grad: bad request"):
        _call(pool, [[1], [2]])
    assert pool.retries == 0


def test_chunks_keep_one_shape_and_merge_back() -> None:
    from ros_difftransfer.nodes.messages import f64

    @dataclass
    class GradRequest:
        task: str
        batch: int
        steps: int
        actuator_targets: object
        deltas: object

    class GradType:
        Request = GradRequest

    @dataclass
    class GradReply:
        losses: object
        gradients: object
        nonfinite: list
        status: int = 0
        message: str = ""

    class Client(FakeClient):
        def call_async(self, request):
            future: Future = Future()
            a = np.frombuffer(request.actuator_targets, float).reshape(request.batch, 2, 1)
            grads = a.copy()
            grads[0] = 0.0
            future.set_result(GradReply(f64(a.sum(axis=(1, 2))), f64(grads), [0] if a[0, 0, 0] == 6 else []))
            self.seen.append(request.batch)
            return future

    clients: list[Client] = []

    def make(kind: str, name: str) -> Client:
        clients.append(Client(f"{name}/{kind}"))
        return clients[-1]

    pool = SimPool(["/a", "/b"], make, timeout_s=5.0, wait_s=1.0)
    actions = np.arange(10, dtype=float).reshape(5, 2, 1)
    parts = pool.batched("rollout_grad", GradType, "t", 2, actions, np.zeros((5, 6)))
    assert [n for _, n in parts] == [3, 2]
    assert [c.seen for c in clients if c.seen] == [[3], [3]]  # the short chunk was padded to 3 rows
    losses, grads = sim_pool.merge_grad(parts, 1, 2)
    np.testing.assert_array_equal(losses, actions.sum(axis=(1, 2)))
    # row 3 is the second chunk's first row, which that sim node reported as not finite
    assert np.isnan(grads[3]).all() and not np.isnan(grads[[0, 1, 2, 4]]).any()
