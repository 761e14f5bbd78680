"""Interference on a shared medium by SINR (channel.interference, docs/channels.md §13.1), against
hand computations of the sonar equation: capture of a strong frame, a far interferer that changes
nothing, SINR without interferers equal to the link budget's SNR, the nested loss threshold, and
the interference range against a closed-form solve (Lambert W)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import lambertw

from channel import budget, phy
from channel.emulation import ChannelSpec, Inbox
from channel.events import Outcome
from channel.interference import Heard, Signal, interfered, interference_range_m, worst_inr
from channel.medium import MediumSpec
from channel.phy import PhyParams
from channel.wire import PathParam, encode, encode_position
from coordinator.errors import ScenarioError
from coordinator.scenario.spec import load

RATE = 1000
RX = (0.0, 0.0, 0.0)
R_BPS, B_HZ = 2400.0, 5000.0  # bursty_shallow_v1's bit rate, the default band
FRAME_BITS = 8 * (8 + 40)  # header + the 40 B message (seq 0)


def spec(interference: str, drop_prob: float = 0.0, **phy_keys: object) -> ChannelSpec:
    """bursty_shallow_v1 with the default sonar receiver on a pure-ALOHA medium."""
    return ChannelSpec(
        model="acoustic", preset="bursty_shallow_v1", drop_prob=drop_prob,
        phy=PhyParams(**phy_keys),  # type: ignore[arg-type]
        medium=MediumSpec(access="aloha", interference=interference),  # type: ignore[arg-type]
    )  # fmt: skip


Frame = tuple[int, int, float, float]  # src, seq, t_sent (s), x (m)


def run(sp: ChannelSpec, frames: list[Frame], until: int) -> dict[tuple[int, int], int]:
    """Frames (src, seq, t_sent, x) into receiver 9 at the origin: {(src, seq): outcome}."""
    box = Inbox(9, RATE, sp, {src: 0.0 for src, *_ in frames})
    for src, seq, t, x in frames:
        box.on_payload(encode(PathParam(src, seq, t, 1.0)), encode_position((x, 0.0, 0.0)), src)
    for k0 in range(1, until):
        box.decide(k0, RX)
        box.deliver(k0, k0 + 1)
    return {(int(e.src), int(e.seq)): int(e.outcome) for e in box.drain_events()}


def snr_db_by_hand(d: float, sl: float = 180.0) -> float:
    """SL − TL − NL of docs/channels.md §8: TL = 15 log10 d + α d/1000, α by Thorp at 25 kHz."""
    f2 = 25.0**2
    alpha = 0.11 * f2 / (1 + f2) + 44 * f2 / (4100 + f2) + 2.75e-4 * f2 + 0.003
    return sl - (15.0 * math.log10(d) + alpha * d / 1000.0) - phy.noise_level_db(25.0, B_HZ, 0.5, 5.0)


def per_by_hand(sinr_db: float) -> float:
    """Coherent BPSK: BER = ½ erfc(√(SINR · B/R)), PER = 1 − (1 − BER)^bits."""
    ber = 0.5 * math.erfc(math.sqrt(10 ** (sinr_db / 10) * B_HZ / R_BPS))
    return 1.0 - (1.0 - ber) ** FRAME_BITS


# vehicle 0 near (100 m), vehicle 1 far (3000 m): 1's frame arrives over [2.0, 2.165) s, 0's over
# [2.117, 2.282) s (0.005 s preamble + 384 bits at 2400 bps = 0.165 s on air; 1500 m/s)
NEAR, FAR = (0, 0, 2.05, 100.0), (1, 0, 0.0, 3000.0)


def test_a_strong_frame_survives_a_weak_one_by_sinr_and_both_are_lost_as_a_collision() -> None:
    s_near, s_far = snr_db_by_hand(100.0), snr_db_by_hand(3000.0)  # ≈ 73.9 and 34.0 dB
    sinr_near = s_near - 10 * math.log10(1 + 10 ** (s_far / 10))  # S/(N + I) with N = 1
    sinr_far = s_far - 10 * math.log10(1 + 10 ** (s_near / 10))
    assert per_by_hand(sinr_near) < 1e-12 and per_by_hand(sinr_far) == 1.0  # by hand: capture
    assert per_by_hand(s_far) < 1e-12  # alone, the far frame would be decoded
    got = run(spec("sinr"), [NEAR, FAR], 2500)
    assert got == {(0, 0): Outcome.DELIVERED, (1, 0): Outcome.INTERFERED}
    got = run(spec("collision"), [NEAR, FAR], 2500)
    assert got == {(0, 0): Outcome.COLLISION, (1, 0): Outcome.COLLISION}
    assert run(spec("sinr"), [FAR], 2500) == {(1, 0): Outcome.DELIVERED}


def test_the_medium_computes_the_hand_snr_of_each_frame_and_the_worst_sinr() -> None:
    box = Inbox(9, RATE, spec("sinr"), {0: 0.0, 1: 0.0})
    for src, seq, t, x in (NEAR, FAR):
        box.on_payload(encode(PathParam(src, seq, t, 1.0)), encode_position((x, 0.0, 0.0)), src)
    box.decide(2051, RX)
    assert box.medium is not None
    near, far = sorted(box.medium.heard, key=lambda h: h.src)
    assert (far.start, far.end, near.start, near.end) == (2000, 2165, 2117, 2282)
    for h, d in ((near, 100.0), (far, 3000.0)):
        assert h.signal is not None
        assert 10 * math.log10(h.signal.snr) == pytest.approx(snr_db_by_hand(d), abs=1e-9)
    assert far.signal is not None
    assert worst_inr([far], near.start, near.end) == far.signal.snr


def test_a_far_interferer_below_the_noise_changes_nothing_a_nearer_weak_one_only_collides() -> None:
    """At 12 km the interferer's level is ≈ 30 dB below the noise, beyond the interference range
    (10 dB below, ≈ 9.0 km): under either rule the near frame is delivered, as it is alone. At 8 km
    (≈ 3 dB below the noise) it still reaches the receiver: a collision loses the near frame, the
    SINR rule (its SINR ≈ 71 dB) does not."""
    assert snr_db_by_hand(12_000.0) < -20.0 and -5.0 < snr_db_by_hand(8000.0) < 0.0
    near = (0, 0, 10.05, 100.0)  # on air over [10.117, 10.282) s
    assert run(spec("sinr"), [near], 11_000) == {(0, 0): Outcome.DELIVERED}
    for x in (12_000.0, 8000.0):
        far = (1, 0, 10.1 - x / 1500.0, x)  # on air over [10.1, 10.265) s
        for mode in ("sinr", "collision"):
            got = run(spec(mode), [near, far], 11_000)
            want = Outcome.COLLISION if (mode, x) == ("collision", 8000.0) else Outcome.DELIVERED
            assert got[(0, 0)] == want, (mode, x)
            assert got[(1, 0)] == Outcome.LOSS  # too weak to decode: the link's own loss


def test_sinr_without_interferers_is_the_link_budgets_snr_and_decides_as_the_link() -> None:
    """A lone sender whose frames never overlap: each frame's SNR is the link budget's, and with a
    state loss of 30 % and distances across the PER cliff (6.4–7.1 km) every frame is decided
    exactly as without interference, frame for frame."""
    p = PhyParams()
    for d in (100.0, 3000.0, 6700.0):
        row = budget.link_budget(p, R_BPS, FRAME_BITS, [d])[0]
        box = Inbox(9, RATE, spec("sinr"), {0: 0.0})
        box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)), encode_position((d, 0.0, 0.0)), 0)
        box.decide(1, RX)
        assert box.medium is not None and box.medium.heard[0].signal is not None
        assert 10 * math.log10(box.medium.heard[0].signal.snr) == pytest.approx(row.snr_db, abs=1e-9)
    xs = np.linspace(6400.0, 7100.0, 60)  # 12 m apart: the frames, 1 s apart, never overlap
    frames = [(0, k, 1.0 * k, float(x)) for k, x in enumerate(xs)]
    got = {m: run(spec(m, drop_prob=0.3), frames, 65_000) for m in ("sinr", "collision")}
    assert got["sinr"] == got["collision"]
    counts = {o: list(got["sinr"].values()).count(o) for o in (Outcome.DELIVERED, Outcome.LOSS)}
    assert counts[Outcome.DELIVERED] > 5 and counts[Outcome.LOSS] > 20  # the cliff is crossed


def _per(x: float, bits: int) -> float:
    return 1.0 - (1.0 - 0.5 * math.erfc(math.sqrt(x))) ** bits


@pytest.mark.parametrize("inr", [0.05, 0.3, 1.0])
def test_the_interference_loss_is_the_link_draw_nested_in_the_sinr_per(inr: float) -> None:
    """With state loss h and link PER(SNR), the link keeps the frame iff u ≥ p = 1 − (1 − PER)(1 − h);
    interference then loses it iff u < 1 − (1 − PER(SINR))(1 − h), SINR = SNR/(1 + INR). Draws a
    hair either side of both thresholds; closed forms with math.erfc and powers."""
    p, h, x, bits = PhyParams(), 0.2, 6.0, 384
    p_link = 1 - (1 - _per(x, bits)) * (1 - h)
    p_sinr = 1 - (1 - _per(x / (1 + inr), bits)) * (1 - h)
    assert p_link < p_sinr - 1e-6 and p_sinr < 1 - 1e-6
    for u, lost in ((p_link, True), (p_sinr - 1e-9, True), (p_sinr + 1e-9, False), ((1 + p_sinr) / 2, False)):
        sig = Signal(10.0, x * R_BPS / B_HZ, x, bits, p_link, u)
        assert interfered(p, sig, inr) is lost, (u, inr)
    assert not interfered(p, Signal(10.0, 1.0, x, bits, p_link, p_link), 0.0)


def test_the_worst_sinr_is_taken_where_most_interference_overlaps() -> None:
    """Frame [0, 100); interferers A [−50, 30) INR 2, B [20, 60) INR 3, C [70, 200) INR 4: the sum
    peaks at 5 over [20, 30), against C's 4 alone; ends are open (a frame ending at 0 counts not)."""
    sig = [Signal(1.0, s, 1.0, 8, 0.0, 0.5) for s in (2.0, 3.0, 4.0, 100.0)]
    a, b, c, d = (Heard(s, e, i, 0, True, g) for i, ((s, e), g) in enumerate(
        zip(((-50, 30), (20, 60), (70, 200), (-10, 0)), sig, strict=True)))  # fmt: skip
    assert worst_inr([a, b, c, d], 0, 100) == 5.0
    assert worst_inr([a, c, d], 0, 100) == 4.0
    assert worst_inr([d], 0, 100) == 0.0


@pytest.mark.parametrize(
    ("keys", "floor"),
    [({}, 10.0), ({"source_level_db": 165.0}, 10.0), ({"spreading": 2.0}, 0.0),
     ({"frequency_khz": 10.0, "bandwidth_khz": 4.0, "directivity_db": 6.0}, 20.0)],
)  # fmt: skip
def test_the_interference_range_solves_the_sonar_equation(keys: dict[str, float], floor: float) -> None:
    """SL + DI − TL(R) = NL − X with TL = 10k log10 R + a R (a = α/1000 per m): with c = 10k/ln 10,
    ln R + (a/c) R = T/c, so R = (c/a) W((a/c) e^{T/c}), T = SL + DI − NL + X (Lambert W)."""
    p = PhyParams(**keys)  # type: ignore[arg-type]
    c, a = 10.0 * p.spreading / math.log(10.0), p.alpha_db_per_km / 1000.0
    t = p.source_level_db + p.directivity_db - p.noise_level_db + floor
    want = c / a * float(lambertw(a / c * math.exp(t / c)).real)
    assert interference_range_m(p, floor) == pytest.approx(want, rel=1e-12)
    box = Inbox(9, RATE, ChannelSpec(
        model="acoustic", preset="bursty_shallow_v1", phy=p,
        medium=MediumSpec(access="aloha", interference_floor_db=floor),
    ), {})  # fmt: skip
    assert box.medium is not None and box.medium.reach_m == interference_range_m(p, floor)


def test_the_default_interference_range_is_about_9_km() -> None:
    """The worked example of docs/channels.md §8 (SL 180 dB, NL 75.5 dB): 10 dB below the noise at
    TL = 114.5 dB, i.e. 15 log10 R + 6.1 R/km = 114.5 dB: R ≈ 9.0 km (docs/channels.md §13.1)."""
    r = interference_range_m(PhyParams(), 10.0)
    assert 8950.0 < r < 9100.0
    assert snr_db_by_hand(r) == pytest.approx(-10.0, abs=1e-9)


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["channel.medium.interference='sinr'"],
         "channel.medium: interference = 'sinr' needs a [channel.phy] receiver"),
        (["channel.medium.interference_floor_db=6.0"],
         "channel.medium: interference_floor_db sets the interference range from a [channel.phy]"),
        (["channel.medium.interference='capture'"], "channel.medium.interference: must be one of"),
        (["channel.medium.interference_floor_db=-1.0", "channel.phy.fading='none'"],
         "channel.medium.interference_floor_db: must lie in [0, 100] dB, got -1.0"),
    ],
)  # fmt: skip
def test_bad_interference_keys_are_refused_in_one_line(
    scenarios_dir: Path, sets: list[str], message: str
) -> None:
    base = ["channel.model='acoustic'", "channel.preset='bursty_shallow_v1'", "channel.medium.access='aloha'"]
    with pytest.raises(ScenarioError) as err:
        load(scenarios_dir / "case2.toml", [*base, *sets])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_restored_medium_holds_the_same_frames_and_decides_alike() -> None:
    """The heard frames' signals (powers, draws) are part of the snapshot: a medium restored from it
    (through JSON, as plain data) holds equal frames and takes the same SINR decisions."""
    box = Inbox(9, RATE, spec("sinr"), {0: 0.0, 1: 0.0})
    for src, seq, t, x in (NEAR, FAR):
        box.on_payload(encode(PathParam(src, seq, t, 1.0)), encode_position((x, 0.0, 0.0)), src)
    box.decide(2051, RX)
    assert box.medium is not None
    twin = Inbox(9, RATE, spec("sinr"), {0: 0.0, 1: 0.0}).medium
    assert twin is not None
    twin.restore(json.loads(json.dumps(box.medium.snapshot())))
    assert twin.heard == box.medium.heard and all(h.signal is not None for h in twin.heard)
    for h in twin.heard:
        assert twin.fate(h.start, h.end, h.src, h.seq) == box.medium.fate(h.start, h.end, h.src, h.seq)
    far, near = sorted(twin.heard)
    assert [twin.fate(h.start, h.end, h.src, h.seq) for h in (far, near)] == ["interfered", None]
