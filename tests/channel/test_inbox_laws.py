"""The inbox's timing and bookkeeping against closed forms (docs/design.md §5, §6).

* The lockstep lookahead is the number of whole control steps within the smallest delay a
  message can have: k with k/rate ≤ d_min < (k + 1)/rate (at least one step), so a window of k
  steps never holds the arrival of a message sent inside it, and no longer window would do.
* Every message received is accounted for once: delivered, superseded by a newer (or the same)
  sequence number of its sender, or dropped. A copy of a message delivered already changes nothing.
"""

from __future__ import annotations

import math

import pytest

from channel.emulation import MIN_PAYLOAD_BYTES, ChannelSpec, Inbox, on_air_bytes
from channel.wire import PathParam, encode, encode_position

RATE = 1000


@pytest.mark.parametrize("latency_s", [0.0, 0.0004, 0.05, 0.1234, 0.2999, 0.3])
def test_the_lookahead_is_the_whole_steps_within_the_smallest_delay(latency_s: float) -> None:
    spec = ChannelSpec(model="acoustic", preset="short_range_fast_v1", latency_s=latency_s)
    model = spec.link_model()
    # T_fix + T_pre + 8 (header + smallest payload) / R, at distance 0 without jitter
    d_min = (
        latency_s
        + model.preamble_s
        + 8 * (model.header_bytes + on_air_bytes(model, MIN_PAYLOAD_BYTES)) / 4800
    )
    k = spec.min_delay_steps(RATE)
    assert k == max(1, math.floor(d_min * RATE + 1e-9))
    assert k == 1 or k / RATE <= d_min + 1e-12
    assert (k + 1) / RATE > d_min
    box = Inbox(1, RATE, spec, {0: 0.0})  # and no message arrives sooner than k steps after sending
    for seq in range(50):
        sent = 3 * seq
        box.on_payload(encode(PathParam(0, seq, sent / RATE, 0.0)), encode_position((0.0, 0.0, 0.0)), 0)
    box.decide(200, (0.0, 0.0, 0.0))
    box.deliver(200, 10_000)
    arrivals = [round(e.t_sent * RATE + e.delay * RATE) for e in box.drain_events()]
    assert len(arrivals) == 50 and min(a - 3 * s for s, a in enumerate(arrivals)) >= k - 1e-6


def test_a_repeated_copy_of_a_message_is_delivered_once() -> None:
    box = Inbox(1, RATE, ChannelSpec(), {0: 0.0})
    for seq, copies in ((0, 1), (1, 2), (2, 1), (3, 3)):
        payload = encode(PathParam(0, seq, (10 * seq) / RATE, 1.0 + seq))
        for _ in range(copies):
            box.on_payload(payload, None, 0)
    box.decide(100, (0.0, 0.0, 0.0))
    box.deliver(100, 200)
    st = box.stats
    assert (st.received, st.delivered, st.superseded, st.dropped) == (7, 4, 3, 0)
    assert st.received == st.delivered + st.superseded + st.dropped
    assert box.latest[0].seq == 3 and box.latest[0].s == 4.0
