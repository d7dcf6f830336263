"""The transfer node's sim nodes as one pool: batched calls split over them, lost shares sent again.

A batched call (RolloutGrad or RolloutBatch of B rows) is cut into chunks of ceil(B / N) rows,
N the number of configured sim nodes (the last chunk padded with copies of its first row, so
every chunk has one shape and no sim node compiles a new one when the pool shrinks), and the
chunks go to the members whose services are up, round robin, all at once. A chunk whose call
fails, or that is still out when the call's other chunks are long done (RETRY_FACTOR times the
slowest of them, at least RETRY_MIN_S; for a call of one chunk, times the recent answers to calls
like it), is sent again to a member that answered; its first member becomes a suspect and gets
no new chunks until it answers again (a late answer, or its services going away and coming
back: a restarted node). A sim node killed in the middle of a call so costs that call one
retry of its chunk, not the transfer; a chunk whose node leaves the graph (its DDS participant
is gone within seconds of its death) is sent again at once, and when no other node is left the
call fails with PeerLost naming the node. A request the sim node refuses as invalid is not retried.

Members may run on other hosts: DDS finds them (same ROS_DOMAIN_ID, discovery range SUBNET).
Call only from a worker thread (the executor spins elsewhere, see :func:`.peers.call_peer`).
"""

from __future__ import annotations

import math
import statistics
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ros_difftransfer.nodes.messages import STATUS_INVALID, STATUS_OK, f64, from_f64
from ros_difftransfer.nodes.peers import PeerError, PeerLost, PeerTimeout, ros_env_hint

RETRY_MIN_S = 5.0
RETRY_FACTOR = 3.0
HISTORY = 8
KINDS = ("rollout", "rollout_batch", "rollout_grad")


@dataclass(eq=False)
class Member:
    """One sim node of the pool: its clients (one per service kind) and how it has answered."""

    name: str
    clients: dict[str, Any]
    suspect: bool = False
    gone_since_suspect: bool = False
    late: list[tuple[Any, float]] = field(default_factory=list)  # (future, sent at) of chunks sent again

    def ready(self, kind: str) -> bool:
        return bool(self.clients[kind].service_is_ready())


@dataclass(eq=False)
class _Try:
    """One chunk sent to one member."""

    member: Member
    future: Any
    sent: float
    handled: bool = False


class SimPool:
    """The sim nodes `names` as one pool (see the module docstring). `make_client(kind, name)`
    creates the client of service `<name>/<kind>`."""

    def __init__(
        self, names: Sequence[str], make_client: Callable[[str, str], Any], *, timeout_s: float, wait_s: float
    ) -> None:
        if not names:
            raise ValueError("a sim pool needs at least one sim node")
        self.members = [Member(n, {k: make_client(k, n) for k in KINDS}) for n in names]
        self.timeout_s, self.wait_s = float(timeout_s), float(wait_s)
        self.retries = 0
        self.calls = 0  # batched calls (a call split into chunks counts once)
        self.chunks_by_node: Counter[str] = Counter()
        self._history: dict[tuple[str, int], deque[float]] = {}
        self._next = 0
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ members

    def _refresh(self, kind: str) -> None:
        """Re-admit suspects that answered late or whose services went away and came back."""
        now = time.monotonic()
        for m in self.members:
            if not m.suspect:
                continue
            answered = False
            keep = []
            for fut, sent in m.late:
                if fut.done():
                    answered = answered or (fut.exception() is None)
                elif now - sent > self.timeout_s:
                    _forget(m, kind, fut)
                else:
                    keep.append((fut, sent))
            m.late = keep
            if not m.ready(kind):
                m.gone_since_suspect = True
            elif answered or m.gone_since_suspect:
                m.suspect, m.gone_since_suspect = False, False

    def _usable(self, kind: str) -> list[Member]:
        """Members up for `kind` and not suspect (all that are up when every one is suspect);
        waits up to wait_s for one to appear."""
        deadline = time.monotonic() + self.wait_s
        while True:
            self._refresh(kind)
            up = [m for m in self.members if m.ready(kind)]
            good = [m for m in up if not m.suspect]
            if good or up:
                return good or up
            left = deadline - time.monotonic()
            if left <= 0:
                names = ", ".join(m.name for m in self.members)
                raise PeerTimeout(
                    f"no sim node of the pool ({names}) offers {kind} after {self.wait_s:g} s: "
                    f"are they running ({ros_env_hint()})?"
                )
            self.members[0].clients[kind].wait_for_service(timeout_sec=min(0.25, left))

    def _typical(self, kind: str, rows: int) -> float | None:
        past = self._history.get((kind, rows))
        return statistics.median(past) if past else None

    def _record(self, kind: str, rows: int, seconds: float) -> None:
        self._history.setdefault((kind, rows), deque(maxlen=HISTORY)).append(seconds)

    # ------------------------------------------------------------------ calls

    def call(self, kind: str, requests: Sequence[Any], rows: int) -> list[Any]:
        """Send `requests` (the chunks of one call, `rows` rows each) over the pool; their
        responses in order. PeerError when a chunk is refused as invalid or every member failed it,
        PeerTimeout when one is not answered within timeout_s."""
        with self._lock:
            return self._call(kind, list(requests), rows)

    def _call(self, kind: str, requests: list[Any], rows: int) -> list[Any]:
        self.calls += 1
        usable = self._usable(kind)
        woke = threading.Event()
        tries: dict[int, list[_Try]] = {i: [] for i in range(len(requests))}
        results: dict[int, Any] = {}
        finished: list[float] = []

        def send(i: int, member: Member) -> None:
            future = member.clients[kind].call_async(requests[i])
            future.add_done_callback(lambda _f: woke.set())
            tries[i].append(_Try(member, future, time.monotonic()))

        def resend(i: int) -> bool:
            """Chunk i to a member that has not had it, the least busy first; False when there is none."""
            tried = {id(t.member) for t in tries[i]}
            others = [m for m in self.members if id(m) not in tried and m.ready(kind)]
            if not others:
                return False
            busy = Counter(id(t.member) for ts in tries.values() for t in ts if not t.future.done())
            others.sort(key=lambda m: (m.suspect, busy[id(m)]))
            self.retries += 1
            send(i, others[0])
            return True

        for i in range(len(requests)):
            send(i, usable[(self._next + i) % len(usable)])
        self._next += len(requests)
        deadline = time.monotonic() + self.timeout_s
        try:
            while len(results) < len(requests):
                woke.wait(0.05)
                woke.clear()
                now = time.monotonic()
                for i, attempts in tries.items():
                    for t in list(attempts):
                        if i in results or t.handled or not t.future.done():
                            continue
                        t.handled = True
                        response = t.future.result() if t.future.exception() is None else None
                        if response is not None and response.status == STATUS_OK:
                            results[i] = response
                            finished.append(now - t.sent)
                            self._record(kind, rows, now - t.sent)
                            self.chunks_by_node[t.member.name] += 1
                            t.member.suspect = False
                            continue
                        if response is not None and response.status == STATUS_INVALID:
                            raise PeerError(
                                f"the sim node {t.member.name} refused {kind}: {response.message}", STATUS_INVALID
                            )
                        why = response.message if response is not None else str(t.future.exception())
                        t.member.suspect = True
                        if not resend(i) and all(a.handled for a in attempts):
                            raise PeerError(f"every sim node of the pool failed {kind}: {why}")
                # Lost members: a chunk out to a node whose service left the graph (it died or was stopped).
                for i, attempts in tries.items():
                    for t in attempts:
                        if i in results or t.handled or t.future.done() or t.member.ready(kind):
                            continue
                        t.handled = True
                        _forget(t.member, kind, t.future)
                        t.member.suspect = True
                        if not resend(i) and all(a.handled for a in attempts):
                            raise PeerLost(
                                f"the sim node went away while answering {t.member.name}/{kind} "
                                f"({now - t.sent:.1f} s into the call): no node serves it any more, so it "
                                f"died or was stopped; the request is lost"
                            )
                # Stragglers: a chunk's latest attempt out much longer than its peers (or past calls) took.
                limit = self._limit(kind, rows, finished)
                for i, attempts in tries.items():
                    latest = attempts[-1]
                    if i in results or latest.future.done() or limit is None or now - latest.sent <= limit:
                        continue
                    if resend(i):
                        latest.member.suspect = True
                        latest.member.late.append((latest.future, latest.sent))
                if now > deadline:
                    waiting = sorted({a[-1].member.name for i, a in tries.items() if i not in results})
                    raise PeerTimeout(
                        f"the sim node(s) {', '.join(waiting)} did not answer {kind} within "
                        f"{self.timeout_s:g} s (raise sim_timeout_s if they are busy compiling)"
                    )
        finally:
            for attempts in tries.values():
                for t in attempts:
                    if not t.future.done() and all(t.future is not f for f, _ in t.member.late):
                        _forget(t.member, kind, t.future)
        return [results[i] for i in range(len(requests))]

    def _limit(self, kind: str, rows: int, finished: list[float]) -> float | None:
        if finished:
            return max(RETRY_MIN_S, RETRY_FACTOR * max(finished))
        typical = self._typical(kind, rows)
        return None if typical is None else max(RETRY_MIN_S, RETRY_FACTOR * typical)

    # ------------------------------------------------------------------ the batched services

    def chunk_rows(self, batch: int) -> int:
        return max(1, math.ceil(batch / len(self.members)))

    def batched(
        self, kind: str, srv_type: Any, task: str, steps: int, actions: np.ndarray, deltas: np.ndarray
    ) -> list[tuple[Any, int]]:
        """A RolloutGrad or RolloutBatch of B rows over the pool: (response, rows used) per chunk."""
        actions, deltas = np.asarray(actions, float), np.asarray(deltas, float)
        batch = len(actions)
        c = self.chunk_rows(batch)
        requests, used = [], []
        for start in range(0, batch, c):
            a, d = actions[start : start + c], deltas[start : start + c]
            n = len(a)
            if n < c:
                a = np.concatenate([a, np.repeat(a[:1], c - n, axis=0)])
                d = np.concatenate([d, np.repeat(d[:1], c - n, axis=0)])
            requests.append(srv_type.Request(task=task, batch=c, steps=steps, actuator_targets=f64(a), deltas=f64(d)))
            used.append(n)
        return list(zip(self.call(kind, requests, c), used, strict=True))


def _forget(member: Member, kind: str, future: Any) -> None:
    remove = getattr(member.clients[kind], "remove_pending_request", None)
    if remove is not None:
        try:
            remove(future)
        except Exception:  # noqa: BLE001 - already answered or gone
            pass


def merge_grad(parts: list[tuple[Any, int]], m: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """L_task (B,) and dL/dA (B, T, m) of a pooled RolloutGrad, NaN where the sim node reported
    a non-finite gradient (it sends zeros there)."""
    losses, grads = [], []
    for response, n in parts:
        g = from_f64(response.gradients).reshape(-1, steps, m)[:n].copy()
        bad = [i for i in response.nonfinite if i < n]
        g[bad] = np.nan
        losses.append(from_f64(response.losses)[:n])
        grads.append(g)
    return np.concatenate(losses), np.concatenate(grads)


def merge_rollouts(parts: list[tuple[Any, int]]) -> tuple[np.ndarray, np.ndarray]:
    """L_task (B,) and the final object joint (B,) of a pooled RolloutBatch."""
    return (
        np.concatenate([from_f64(r.losses)[:n] for r, n in parts]),
        np.concatenate([from_f64(r.final_object_joint)[:n] for r, n in parts]),
    )
