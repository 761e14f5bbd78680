"""Whole runs on a shared medium against a short, separate reckoning of every collision and
half-duplex loss (docs/channels.md §3, §4, §9, §13), and the lockstep windows on a medium against
a hand computation (docs/design.md §5, docs/channels.md §12).

The reckoning takes from a run only what was sent, by whom and when (the channel events' src, seq
and t_sent), where each vehicle was (the trajectories, recorded at every step) and which frames
the link's own loss model dropped (a random draw it cannot know). Everything else, the frame
sizes, the airtimes, the arrival steps, the on-air intervals and which of them overlap, it works
out from the documented rules and the modem numbers of docs/channels.md §10, without calling the
product's airtime, arrival or overlap code. The run's outcomes must then agree exactly.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pytest

from channel.events import Outcome
from coordinator.engines.clock import lockstep_windows
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load

DURATION = 60.0
Key = tuple[int, int, int]  # (receiver, sender, seq)
Names = list[str]


@dataclass(frozen=True)
class Modem:
    """The modem numbers of a preset as docs/channels.md §10 states them (T_fix is 0 in both)."""

    preamble_s: Fraction
    header_bytes: int
    bitrate_bps: int
    sound_speed_mps: float


MODEMS = {
    "short_range_fast_v1": Modem(Fraction(5, 1000), 8, 4800, 1500.0),
    "bursty_shallow_v1": Modem(Fraction(5, 1000), 8, 2400, 1500.0),
}


def payload_bytes(seq: int) -> int:
    """The encoded coordination message (docs/channels.md §4): 40 B while seq < 128, 41 up to 255,
    42 up to 65 535."""
    assert seq < 65_536
    return 40 if seq < 128 else 41 if seq < 256 else 42


def airtime_steps(modem: Modem, seq: int, rate: int) -> int:
    """T_pre + T_ser, T_ser = 8 (L_payload + L_header) / R (§4), rounded up to whole steps (§13);
    exact rational arithmetic, so a whole number of steps stays whole."""
    t = modem.preamble_s + Fraction(8 * (payload_bytes(seq) + modem.header_bytes), modem.bitrate_bps)
    return max(1, math.ceil(t * rate))


@dataclass(frozen=True)
class Frame:
    src: int
    seq: int
    k: int  # the send step
    air: int  # steps on air


def frames_sent(res: FormationResult, modem: Modem, rate: int) -> list[Frame]:
    """Every frame the run put on the medium, from the receivers' channel events: each message
    decided anywhere carries its sender, sequence number and send time."""
    seen: dict[tuple[int, int], float] = {}
    for ev in res.events.values():
        for e in ev[ev["outcome"] != Outcome.WAITED]:
            seen[(int(e["src"]), int(e["seq"]))] = float(e["t_sent"])
    return [Frame(s, q, round(t * rate), airtime_steps(modem, q, rate)) for (s, q), t in seen.items()]


def position(res: FormationResult, name: str, k: int) -> np.ndarray:
    tr = res.vehicles[name].traj
    return np.array([tr["x"][k], tr["y"][k], tr["z"][k]])


def arrival(
    res: FormationResult, names: Names, f: Frame, dst: int, modem: Modem, rate: int
) -> tuple[int, float]:
    """(arrival step, delay s) of frame ``f`` at vehicle ``dst``. The delay is T_pre + T_ser + d/c
    (§3, §4; T_fix = 0, no jitter), d from the sender's position at sending to the receiver's at
    the start of the window that decides the frame (§3): on a medium a window ends right after
    every transmit opportunity (§12), so that window starts at k + 1. Delivered at the first step
    at or after the arrival, at least one step after sending (docs/design.md §6); the arrival is a
    float, so "at or after" allows it a 1e-9-step rounding hair, the tolerance shoal also uses."""
    d = float(np.linalg.norm(position(res, names[f.src], f.k) - position(res, names[dst], f.k + 1)))
    air_s = float(modem.preamble_s) + 8 * (payload_bytes(f.seq) + modem.header_bytes) / modem.bitrate_bps
    delay = air_s + d / modem.sound_speed_mps
    return max(f.k + 1, math.ceil((f.k / rate + delay) * rate - 1e-9)), delay


def overlaps(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Half-open step intervals [a0, a1) and [b0, b1) share a step (equal ends do not)."""
    return a[0] < b[1] and b[0] < a[1]


def medium_losses(
    frames: list[Frame], arrive: dict[Key, int], link_lost: set[Key],
    n: int, steps: int, half_duplex: bool = True, collisions: bool = True, lost_occupy: bool = True,
) -> dict[Key, Outcome]:  # fmt: skip
    """{(dst, src, seq): COLLISION or HALF_DUPLEX} for every frame the medium spoils (§9, §13).

    At receiver j a frame arriving at step a occupies [a − airtime, a); j's own frame sent at k
    occupies [k, k + airtime). A frame the link's loss model dropped (``link_lost``) is not
    delivered but still occupies the medium; every frame is within range in Case 2 and no link is
    in an outage. A frame still to deliver is lost to half-duplex if it overlaps one of j's own,
    else to a collision if it overlaps any other frame heard at j (lost or not: no capture). Only
    frames arriving before the run's end are decided. The switches turn a rule off, to show that
    the comparison notices."""
    out: dict[Key, Outcome] = {}
    for j in range(n):
        own = [(f.k, f.k + f.air) for f in frames if f.src == j]
        heard = {
            (f.src, f.seq): (arrive[(j, f.src, f.seq)] - f.air, arrive[(j, f.src, f.seq)])
            for f in frames
            if f.src != j and (lost_occupy or (j, f.src, f.seq) not in link_lost)
        }
        for (src, seq), iv in heard.items():
            if (j, src, seq) in link_lost or iv[1] >= steps:
                continue
            if half_duplex and any(overlaps(iv, o) for o in own):
                out[(j, src, seq)] = Outcome.HALF_DUPLEX
            elif collisions and any(overlaps(iv, other) for key, other in heard.items() if key != (src, seq)):
                out[(j, src, seq)] = Outcome.COLLISION
    return out


def scenario(name: str, *sets: str) -> Scenario:
    return load(resolve_scenario_path(name), [f"run.duration={DURATION}", "run.record_rate=1000", *sets])


@functools.cache
def run(name: str, *sets: str) -> tuple[Scenario, FormationResult]:
    """One in-process run of ``name`` with ``sets`` (shared by the tests that read it)."""
    sc = scenario(name, *sets)
    return sc, run_formation(sc, "fosmo", checkpoint_every=0.0)


def by_receiver(res: FormationResult, names: Names) -> dict[Key, tuple[Outcome, int, float]]:
    """{(dst, src, seq): (outcome, step, delay)} of every decision the run logged."""
    out = {}
    for j, name in enumerate(names):
        ev = res.events[name]
        for e in ev[ev["outcome"] != Outcome.WAITED]:
            key = (j, int(e["src"]), int(e["seq"]))
            out[key] = (Outcome(int(e["outcome"])), int(e["step"]), float(e["delay"]))
    return out


@dataclass
class Reckoning:
    logged: dict[Key, tuple[Outcome, int, float]]  # the run's decisions
    frames: list[Frame]
    arrive: dict[Key, int]  # reckoned arrival steps
    link_lost: set[Key]  # dropped by the link's loss model (taken from the run)
    want: dict[Key, Outcome]  # reckoned medium losses

    def logged_as(self, *outcomes: Outcome) -> set[Key]:
        return {key for key, (o, _, _) in self.logged.items() if o in outcomes}

    def wanted_as(self, outcome: Outcome) -> set[Key]:
        return {key for key, o in self.want.items() if o == outcome}


def reckon(sc: Scenario, res: FormationResult) -> Reckoning:
    """The run's decisions and the reckoned medium losses, after checking that every decision's
    delay, and the step of every decision taken on arrival, are the reckoned ones."""
    names, rate, steps = [v.name for v in sc.vehicles], sc.run.rate, sc.run.steps
    modem = MODEMS[sc.channel.preset]
    assert np.array_equal(np.round(res.vehicles[names[0]].traj["t"] * rate), np.arange(steps))  # every step
    frames = frames_sent(res, modem, rate)
    logged = by_receiver(res, names)
    arrive = {}
    for f in frames:
        for j in range(len(names)):
            if j == f.src:
                continue
            arrive[(j, f.src, f.seq)], delay = arrival(res, names, f, j, modem, rate)
            got = logged.get((j, f.src, f.seq))
            if got is not None:
                assert got[2] == pytest.approx(delay, abs=1e-9), (j, f)
                if got[0] != Outcome.LOSS:  # decided when it arrives
                    assert got[1] == arrive[(j, f.src, f.seq)], (j, f, got)
    assert not {o for o, _, _ in logged.values()} & {Outcome.RANGE, Outcome.OUTAGE, Outcome.TOPOLOGY}
    link_lost = {key for key, (o, _, _) in logged.items() if o == Outcome.LOSS}
    medium = sc.channel.medium
    want = medium_losses(frames, arrive, link_lost, len(names), steps, medium.half_duplex, medium.collisions)
    return Reckoning(logged, frames, arrive, link_lost, want)


@pytest.mark.parametrize("loss", [(), ("channel.drop_prob=0.2",)], ids=["preset-loss", "drop-0.2"])
def test_every_aloha_collision_and_half_duplex_loss_is_the_reckoned_one(loss: tuple[str, ...]) -> None:
    r = reckon(*run("case2_aloha", *loss))
    for outcome in (Outcome.COLLISION, Outcome.HALF_DUPLEX):
        assert r.logged_as(outcome) == r.wanted_as(outcome), outcome.label
        assert len(r.wanted_as(outcome)) > 20, outcome.label  # the comparison can fail
    survived = r.logged_as(Outcome.DELIVERED, Outcome.SUPERSEDED)
    assert len(survived) > 100 and not survived & set(r.want)
    if loss:
        assert len(r.link_lost) > 50  # lost frames that still occupied the medium


@pytest.mark.parametrize("loss", [(), ("channel.drop_prob=0.2",)], ids=["preset-loss", "drop-0.2"])
def test_tdma_loses_nothing_to_the_medium_and_the_reckoning_agrees(loss: tuple[str, ...]) -> None:
    r = reckon(*run("case2_tdma", *loss))
    assert r.want == {} and not r.logged_as(Outcome.COLLISION, Outcome.HALF_DUPLEX)
    assert len(r.logged) == 2 * 3 * round(DURATION / 0.75)  # every slot's frame decided at both others
    assert len(r.link_lost) > 50


def test_a_reckoning_without_any_one_rule_would_disagree() -> None:
    """The reference bites: leave out half-duplex, or collisions, or let the frames the loss model
    dropped fall silent, and the losses of the ALOHA run with drop_prob 0.2 no longer match."""
    sc, res = run("case2_aloha", "channel.drop_prob=0.2")
    r = reckon(sc, res)
    got = r.logged_as(Outcome.COLLISION, Outcome.HALF_DUPLEX)
    assert set(r.want) == got
    for rules in ({"half_duplex": False}, {"collisions": False}, {"lost_occupy": False}):
        alt = medium_losses(r.frames, r.arrive, r.link_lost, 3, sc.run.steps, **rules)  # type: ignore[arg-type]
        assert set(alt) != got, rules


def hand_windows(opportunities: Iterable[int], steps: int, lookahead: int) -> list[tuple[int, int]]:
    """docs/design.md §5: a window from k0 ends at max(next opportunity + lookahead, k0 + 1)."""
    opp = sorted(set(opportunities))
    out, k0 = [], 0
    while k0 < steps:
        nxt = next((o for o in opp if o >= k0), steps)
        k1 = min(max(nxt + lookahead, k0 + 1), steps)
        out.append((k0, k1))
        k0 = k1
    return out


def test_tdma_windows_on_a_medium_end_one_step_after_every_slot() -> None:
    """case2_tdma: 0.25 s slots, leader, f1, f2 in slots 0, 1, 2: some vehicle's slot starts every
    250 steps, and on a medium the lookahead is one step, so the windows are [0, 1), [1, 251),
    [251, 501), … Without the medium the lookahead is the smallest delay, T_pre + T_ser of the
    40 B message at 2400 bps, 0.005 + 8 · 48 / 2400 = 0.165 s: 165 steps."""
    sc = scenario("case2_tdma")
    steps = sc.run.steps
    assert lockstep_windows(sc) == [(0, 1)] + [(k, min(k + 250, steps)) for k in range(1, steps, 250)]
    assert lockstep_windows(sc) == hand_windows(range(0, steps, 250), steps, 1)
    plain = scenario("case2_tdma", "channel.medium.access='none'", "channel.comm_period=0.75")
    assert plain.channel.lookahead_steps(sc.run.rate) == 165
    assert lockstep_windows(plain) == hand_windows(range(0, steps, 750), steps, 165)


def test_aloha_windows_end_one_step_after_every_frame_sent() -> None:
    """case2_aloha: a window ends right after each vehicle's transmit opportunity, where it sent
    (periodic sending: a frame at every opportunity), read from the run; without the medium the
    lookahead is 0.005 + 8 · 48 / 4800 = 0.085 s, 85 steps (docs/channels.md §12)."""
    sc, res = run("case2_aloha")
    sent = [f.k for f in frames_sent(res, MODEMS[sc.channel.preset], sc.run.rate)]
    steps = sc.run.steps
    assert lockstep_windows(sc) == hand_windows(sent, steps, 1)
    assert len(lockstep_windows(sc)) == len(set(sent)) + 1  # one per opportunity, and [0, first + 1)
    plain = scenario("case2_aloha", "channel.medium.access='none'")
    assert plain.channel.lookahead_steps(sc.run.rate) == 85
    assert lockstep_windows(plain) == hand_windows(range(0, steps, 1000), steps, 85)


def test_the_modem_numbers_are_the_scenarios() -> None:
    """The table above is what the scenarios resolve to (their preset's numbers, docs/channels.md §10)."""
    for name in ("case2_aloha", "case2_tdma"):
        m = scenario(name).channel.link_model()
        modem = MODEMS[scenario(name).channel.preset]
        assert (m.latency_s, m.jitter_s, m.payload_bytes) == (0.0, 0.0, 0)
        assert (m.preamble_s, m.header_bytes, m.bitrate_bps, m.sound_speed_mps) == (
            float(modem.preamble_s), modem.header_bytes, modem.bitrate_bps, modem.sound_speed_mps,
        )  # fmt: skip


@pytest.mark.xfail(
    strict=True,
    reason="docs/channels.md §9 says senders out to the interference range count on the medium even "
    "when too far away to be decoded; the channel layer puts on the medium only frames the link "
    "delivered or lost to its loss model, not those beyond the comm range (reason 'range')",
)
def test_a_sender_beyond_the_comm_range_but_within_the_interference_range_still_interferes() -> None:
    """bursty_shallow_v1's tiers: comm 2000 m, interference 3000 m. Receiver 2 at the origin;
    vehicle 0 at 2500 m sends at t = 0 (arrival 0.198 + 1.667 s), vehicle 1 at 10 m sends so that
    its frame arrives 10 ms later: the two receptions overlap by most of a frame."""
    from channel.emulation import ChannelSpec, Inbox
    from channel.medium import MediumSpec
    from channel.wire import PathParam, encode, encode_position

    spec = ChannelSpec(model="acoustic", preset="bursty_shallow_v1", medium=MediumSpec(access="aloha"))
    box = Inbox(2, 1000, spec, {0: 0.0, 1: 0.0}, seed=3)
    for src, t, x in ((0, 0.0, 2500.0), (1, 1.680, 10.0)):
        box.on_payload(encode(PathParam(src, 0, t, 1.0)), encode_position((x, 0.0, 0.0)), src)
    for k0 in range(1, 2500):
        box.decide(k0, (0.0, 0.0, 0.0))
        box.deliver(k0, k0 + 1)
    got = {int(e.src): Outcome(int(e.outcome)) for e in box.drain_events()}
    assert got[0] == Outcome.RANGE  # too far to decode
    assert got[1] == Outcome.COLLISION  # shoal: DELIVERED
