"""Low latency without the 64 KiB limit: payloads over PART_BYTES travel in parts
(alecsys_net/net/chunks.py) and arrive whole on every receive path; requests and replies that
would break the link are refused by name."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator

import pytest

from alecsys_net.net.chunks import MAX_OPEN, PART_BYTES, PART_MARK, Joiner, Splitter
from alecsys_net.net.transport import Receive, Sample, TransportError
from alecsys_net.net.zenoh import ZenohConfig, ZenohTransport
from alecsys_net.testing import loopback_endpoint, wait_served, wait_subscribed

SIZES = [0, 100, PART_BYTES, PART_BYTES + 1, 60_000, 65_536, 1_000_000, 5_000_000]


def test_parts_join_back_whatever_the_interleaving() -> None:
    a, b, joiner = Splitter(), Splitter(), Joiner()
    one, two = os.urandom(3 * PART_BYTES + 5), os.urandom(2 * PART_BYTES)
    pa, pb = a.parts(one), b.parts(two)
    assert len(pa) == 4 and all(att.startswith(PART_MARK) for _, att in pa)
    got = [joiner.feed(p, att) for p, att in (pa[0], pb[0], pa[1], pb[1], pa[2], pa[3])]
    assert got == [None, None, None, two, None, one]
    assert joiner.feed(b"plain", None) == b"plain" and joiner.dropped == 0


def test_a_lost_part_drops_its_message_only() -> None:
    s, joiner = Splitter(), Joiner()
    first, second = s.parts(os.urandom(2 * PART_BYTES + 1)), s.parts(b"x" * (PART_BYTES + 1))
    assert joiner.feed(*first[0]) is None
    assert joiner.feed(*first[2]) is None  # part 1 lost
    assert joiner.dropped == 1
    assert joiner.feed(*second[0]) is None and joiner.feed(*second[1]) == b"x" * (PART_BYTES + 1)


def test_a_bad_attachment_is_delivered_raw_and_open_messages_are_bounded() -> None:
    joiner = Joiner()
    assert joiner.feed(b"payload", PART_MARK + b"short") == b"payload"
    for _ in range(MAX_OPEN + 3):  # senders that never finish
        assert joiner.feed(*Splitter().parts(b"y" * (PART_BYTES + 1))[0]) is None
    assert joiner.dropped == 3


@pytest.fixture
def low_latency_pair(request: pytest.FixtureRequest) -> Iterator[tuple[ZenohTransport,
                                                                       ZenohTransport]]:
    ep = loopback_endpoint()
    receive: Receive = request.param
    with ZenohTransport(ZenohConfig(listen=(ep,), low_latency=True)) as a, \
            ZenohTransport(ZenohConfig(connect=(ep,), low_latency=True, receive=receive)) as b:
        yield a, b


@pytest.mark.zenoh
@pytest.mark.parametrize("low_latency_pair", ["pump", "callback", "blocking"], indirect=True)
def test_large_payloads_arrive_whole_on_every_receive_path(
        low_latency_pair: tuple[ZenohTransport, ZenohTransport]) -> None:
    a, b = low_latency_pair
    sent = [os.urandom(n) for n in SIZES]
    sub = b.subscribe("big/x")
    direct: list[bytes] = []
    done = threading.Event()

    def on(s: Sample) -> None:  # the probes of wait_subscribed come here too: kept apart
        if s.payload in sent:
            direct.append(s.payload)
        if s.payload == sent[-1]:
            done.set()

    handle = b.on_sample("big/x", on)
    wait_subscribed(a, sub, "big/x")
    for payload in sent:
        a.publish("big/x", payload)
    got = []
    for _ in sent:
        s = sub.recv(timeout=20)
        assert s is not None
        got.append(s.payload)
    assert got == sent  # and the link survived them all: the last one came too
    assert done.wait(20) and direct[-len(sent):] == sent[-len(direct):]
    handle.close()


@pytest.mark.zenoh
@pytest.mark.parametrize("low_latency_pair", ["pump"], indirect=True)
def test_oversized_requests_and_replies_are_refused_by_name(
        low_latency_pair: tuple[ZenohTransport, ZenohTransport]) -> None:
    a, b = low_latency_pair
    a.serve("svc/big", lambda s: b"r" * (PART_BYTES + 1) if s.payload == b"big" else b"ok")
    assert wait_served(b, "svc/big") == b"ok"
    with pytest.raises(TransportError, match="payload of 32001 bytes exceeds 32000, the "
                                             "low-latency transport's limit for requests"):
        b.request("svc/big", b"q" * (PART_BYTES + 1))
    with pytest.raises(TransportError, match="reply of 32001 bytes exceeds 32000"):
        b.request("svc/big", b"big", timeout=5)
    assert b.request("svc/big", b"again") == b"ok"  # the link is still up


@pytest.mark.zenoh
def test_a_low_latency_fleet_with_messages_over_64_kb_stays_exact() -> None:
    """GA rounds of 3,000 rules replacing half of them: nominations, the children's broadcast
    (1,500 children of 60 bytes: the rule masks travel narrow) and the gather are all over
    64 KB, which broke the low-latency link before they travelled in parts."""
    from test_distributed import run_actions

    from alecsys_net.fleet.layout import encode_fleet
    from alecsys_net.fleet.wire import CycleMsg
    from alecsys_net.ics.classifier_system import ClassifierSystem
    from alecsys_net.ics.exchange import NO_CHILDREN, CycleDown
    from alecsys_net.ics.inprocess import in_process_cs
    from alecsys_net.ics.multiplexer import mux_params
    from alecsys_net.workers.local import zenoh_fleet

    seed, cycles = 4, 300
    params = mux_params(2, population=3000, steady_window=4, ga_share=0.5, life_tax=0.0)
    reference = in_process_cs(params, seed, 2)
    want = run_actions(reference, seed, cycles)
    assert reference.state.ga_rounds > 0
    backend = zenoh_fleet(params, seed, workers=2, topology="star", low_latency=True)
    cs = ClassifierSystem(params, seed, backend)
    sent: list[int] = []
    publish = backend.transport.publish

    def counting(key: str, payload: bytes) -> None:
        sent.append(len(payload))
        publish(key, payload)

    backend.transport.publish = counting  # type: ignore[method-assign]
    try:
        assert run_actions(cs, seed, cycles) == want
        assert cs.population().sha256() == reference.population().sha256()
        assert cs.state.ga_rounds == reference.state.ga_rounds
    finally:
        cs.close()
    assert max(sent) > 65_536
    assert len(encode_fleet(CycleMsg(1, CycleDown(1, (1,), None, NO_CHILDREN)))) < PART_BYTES
