"""A receiver's own stall is not its sender's silence (channel/heartbeat.py ``Watch.awake``), on a
fake clock: after a turn more than ``Timing.stall`` s after the one before, every sender heard so
far has a full deadline again; turns closer than that change nothing."""

from __future__ import annotations

from channel import auth, keys
from channel.heartbeat import BODY, Timing, Watch

KEY = auth.new_key()
COORD = keys.heartbeat("stall-test", "coordinator")
TIMING = Timing(period=0.25, deadline=2.0, stall=1.0)


def _heard_at(t: float) -> Watch:
    watch, signer = Watch(KEY, TIMING), auth.Signer(KEY)
    assert watch.hear(COORD, BODY, signer.seal(COORD, BODY), at=t)
    return watch


def test_a_stall_of_the_receiver_restarts_the_deadline_from_its_waking() -> None:
    watch = _heard_at(10.0)
    watch.awake(10.1)
    watch.awake(13.1)  # 3 s since the last turn: the receiver was stopped
    assert watch.silent(13.1) == []  # 3.1 s after the heartbeat, yet not silent
    assert watch.silent(15.1) == [] and watch.silent(15.101) == [COORD]  # a deadline from 13.1 s


def test_turns_closer_than_the_stall_bound_keep_the_deadline_from_the_heartbeat() -> None:
    watch = _heard_at(10.0)
    for k in range(1, 22):  # a turn every 0.1 s, up to 12.1 s
        watch.awake(10.0 + k * 0.1)
    assert watch.silent(12.1) == [COORD]
    watch = _heard_at(10.0)
    watch.awake(10.5)
    watch.awake(11.5)  # exactly the stall bound: not a stall
    assert watch.silent(12.001) == [COORD]


def test_the_first_turn_is_no_stall_and_an_unheard_sender_stays_unheard() -> None:
    watch = _heard_at(10.0)
    watch.awake(50.0)  # no turn before it: nothing to compare with
    assert watch.silent(50.0) == [COORD]
    empty = Watch(KEY, TIMING)
    empty.awake(0.0)
    empty.awake(100.0)
    assert empty.silent(100.0) == [] and not empty.heard(COORD)
