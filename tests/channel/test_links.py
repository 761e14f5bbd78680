"""channel.links: delay formula, range and loss models, outages, per-link streams, presets (docs/channels.md).

Statistical checks run on fixed seeds, with tolerances of 4 standard errors computed from the sample
size and, for the Markov models, from the chain's asymptotic variance (fundamental matrix).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pytest

from channel.links import (
    DRAWS_PER_MESSAGE,
    PRESET_BASIS,
    PRESETS,
    Bernoulli,
    Decision,
    GilbertElliott,
    LinkModel,
    LinkState,
    NoLoss,
    Outage,
    RangeLoss,
    ThreeState,
    airtime_s,
    decide,
    delay_s,
    draws,
    frames,
    link_rng,
    mean_burst_length,
    min_delay_s,
    packet_s,
    packets,
    per_from_ber,
    serialization_s,
    stationary_distribution,
    stationary_loss,
)

# DESERT MCLinkExtended "dummy data" per 5 s step (docs/channels.md §7.3)
DESERT3 = ThreeState(
    p_good_to_medium=0.1, p_good_to_bad=0.3, p_medium_to_good=0.2, p_medium_to_bad=0.3,
    p_bad_to_good=0.24, p_bad_to_medium=0.4,
)  # fmt: skip
BURSTY_GE = GilbertElliott(p_good_to_bad=1 / 12, p_bad_to_good=1 / 3, loss_in_good=0.01, loss_in_bad=1.0)


def _run(
    model: LinkModel, n: int, seed: int, distance_m: float = 100.0, payload_bytes: int = 24
) -> list[Decision]:
    """n messages 1 s apart on link 0 → 1 of ``seed``, from the good state."""
    u = link_rng(seed, 0, 1).random((n, DRAWS_PER_MESSAGE)).tolist()
    state, out = LinkState(), []
    for k in range(n):
        dec, state = decide(model, state, u[k], float(k), distance_m, payload_bytes)
        out.append(dec)
    return out


def _bursts(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive True in ``lost``."""
    x = np.concatenate(([0], lost.astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(x))
    return edges[1::2] - edges[0::2]


def _asymptotic_var(P: np.ndarray, pi: np.ndarray, f: np.ndarray) -> float:
    """lim n·Var(mean of f(S_k)) for a stationary chain: 2 π·(f̄ ∘ Z f̄) − π·f̄², Z = (I − P + 1π)^-1."""
    fb = f - pi @ f
    Z = np.linalg.inv(np.eye(len(pi)) - P + np.outer(np.ones(len(pi)), pi))
    return float(2 * pi @ (fb * (Z @ fb)) - pi @ fb**2)


def _left_eigvec(P: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eig(P.T)
    x = np.real(v[:, np.argmin(np.abs(w - 1.0))])
    return x / x.sum()


# --------------------------------------------------------------------------------------------------
# delay


def test_delay_matches_hand_computation() -> None:
    m = LinkModel(header_bytes=8, bitrate_bps=4800.0, sound_speed_mps=1500.0)
    for n in (0, 16, 24, 43):
        expected = 1000.0 / 1500.0 + (8 + n) * 8 / 4800.0  # 0.667 s + serialization of 8 + N bytes
        assert delay_s(m, 1000.0, n, 0.0) == pytest.approx(expected, rel=1e-15, abs=0)
    assert delay_s(m, 1000.0, 24, 0.0) == pytest.approx(0.72, abs=1e-12)
    # docs/channels.md §4 worked example: 24 B at 2400 bps over 1 km with a 5 ms preamble ≈ 0.75 s
    ex = LinkModel(preamble_s=0.005, bitrate_bps=2400.0)
    assert delay_s(ex, 1000.0, 24, 0.0) == pytest.approx(0.005 + 0.080 + 2 / 3, abs=1e-12)
    # every term, jitter uniform on [0, jitter_s)
    full = LinkModel(latency_s=0.1, preamble_s=0.005, header_bytes=8, bitrate_bps=2400.0, jitter_s=0.02)
    assert delay_s(full, 300.0, 24, 0.25) == pytest.approx(
        0.1 + 0.005 + 32 * 8 / 2400 + 0.2 + 0.005, abs=1e-12
    )
    assert serialization_s(full, 24) == pytest.approx(32 * 8 / 2400, abs=1e-15)
    dec, _ = decide(full, LinkState(), [0.25, 0.5, 0.5], 10.0, 300.0, 24)
    assert dec.delivered and dec.reason == "delivered"
    assert dec.delay_s == delay_s(full, 300.0, 24, 0.25) and dec.t_arrive_s == 10.0 + dec.delay_s
    # ideal: unlimited bitrate and instantaneous propagation
    assert delay_s(PRESETS["ideal_v1"], 5000.0, 1000, 0.9) == 0.0


def test_min_delay_is_a_lower_bound_over_random_inputs() -> None:
    rng = np.random.default_rng(20240601)
    for _ in range(2000):
        m = LinkModel(
            latency_s=float(rng.choice([0.0, rng.uniform(0, 0.5)])),
            preamble_s=float(rng.uniform(0, 0.05)),
            header_bytes=int(rng.integers(0, 16)),
            bitrate_bps=float(rng.choice([math.inf, rng.uniform(50, 20000)])),
            sound_speed_mps=float(rng.uniform(1400, 1600)),
            jitter_s=float(rng.choice([0.0, rng.uniform(0, 0.1)])),
        )
        n_min = int(rng.integers(0, 64))
        lb = min_delay_s(m, n_min)
        for _ in range(5):
            n = n_min + int(rng.integers(0, 64))
            assert delay_s(m, float(rng.uniform(0, 1e4)), n, float(rng.random())) >= lb
        assert delay_s(m, 0.0, n_min, 0.0) == lb  # the bound is attained: distance 0, jitter 0
    assert min_delay_s(PRESETS["ideal_v1"], 24) == 0.0


# --------------------------------------------------------------------------------------------------
# range


def test_hard_range_cut_off() -> None:
    m = PRESETS["short_range_fast_v1"]
    ok, _ = decide(m, LinkState(), [0.0, 0.999, 0.5], 0.0, 1000.0, 24)  # at the limit: delivered
    assert ok.delivered and ok.loss_prob == pytest.approx(0.01)
    far, _ = decide(m, LinkState(), [0.0, 0.999, 0.5], 0.0, 1000.001, 24)
    assert not far.delivered and far.reason == "range" and far.loss_prob == 1.0
    assert far.delay_s == pytest.approx(delay_s(m, 1000.001, 24, 0.0))  # still reported, for logs


def test_soft_range_edge_and_tiers() -> None:
    m = PRESETS["micromodem_fsk_v1"]  # logistic d50 = 5000 m, w = 250 m, then Bernoulli 10 %
    edge = m.loss
    assert isinstance(edge, RangeLoss)
    assert edge.per_range(5000.0) == 0.5
    assert edge.per_range(5250.0) == pytest.approx(1 / (1 + math.exp(-1)), abs=1e-15)
    assert edge.per_range(0.0) == pytest.approx(math.exp(-20), rel=1e-8)
    per = [edge.per_range(d) for d in np.linspace(0, 10000, 101)]
    assert all(b >= a for a, b in zip(per, per[1:], strict=False))
    # at d50: range drop below 0.5, state loss in [0.5, 0.55), delivered above
    for u, reason in ((0.49, "range"), (0.52, "loss"), (0.56, "delivered")):
        dec, _ = decide(m, LinkState(), [0.0, u, 0.0], 0.0, 5000.0, 24)
        assert dec.reason == reason and dec.loss_prob == pytest.approx(0.55)
    assert decide(m, LinkState(), [0.0, 0.9999, 0.0], 0.0, 50_000.0, 24)[0].reason == "range"
    # tiers: nothing decoded beyond Rc; Rd and Ri drop nothing here
    b = PRESETS["bursty_shallow_v1"]
    assert decide(b, LinkState(), [0.0, 0.5, 0.5], 0.0, 2000.0, 24)[0].delivered
    assert decide(b, LinkState(), [0.0, 0.5, 0.5], 0.0, 2000.5, 24)[0].reason == "range"
    # the empirical rate at the edge matches the logistic
    run = _run(LinkModel(loss=RangeLoss(d50_m=5000.0, width_m=250.0)), 20_000, 3, distance_m=5250.0)
    p, n = 1 / (1 + math.exp(-1)), len(run)
    assert abs(sum(d.reason == "range" for d in run) / n - p) < 4 * math.sqrt(p * (1 - p) / n)


# --------------------------------------------------------------------------------------------------
# outages and stream alignment


def test_outage_drops_and_keeps_the_streams_aligned() -> None:
    model = LinkModel(
        header_bytes=8,
        bitrate_bps=2400.0,
        jitter_s=0.05,
        loss=RangeLoss(d50_m=800.0, width_m=50.0, base=BURSTY_GE),
    )
    outages = (Outage(100.0, 150.0), Outage(400.0, 401.0))

    def run(with_outages: bool) -> tuple[list[Decision], list[LinkState], Mapping[str, Any]]:
        rng, state = link_rng(7, 2, 5), LinkState()
        decs, states = [], []
        for k in range(600):
            dec, state = decide(
                model, state, draws(rng), float(k), 700.0, 24, outages if with_outages else ()
            )
            decs.append(dec)
            states.append(state)
        return decs, states, rng.bit_generator.state

    d_out, s_out, rng_out = run(True)
    d_ref, s_ref, rng_ref = run(False)
    assert rng_out == rng_ref  # the same number of draws consumed
    assert s_out == s_ref  # the Markov chain moved the same way through the outages
    down = {k for k in range(600) if any(o.covers(float(k)) for o in outages)}
    assert len(down) == 51 and 150 not in down and 400 in down  # [t1, t2)
    for k in range(600):
        if k in down:
            assert d_out[k].reason == "outage" and not d_out[k].delivered
            assert d_out[k]._replace(delivered=d_ref[k].delivered, reason=d_ref[k].reason) == d_ref[k]
        else:
            assert d_out[k] == d_ref[k], k  # e.g. the message right after an outage is unchanged
    assert {d.reason for d in d_ref} == {"delivered", "loss", "range"}


def test_loss_uses_the_current_state_then_the_state_moves() -> None:
    gilbert = LinkModel(loss=GilbertElliott(p_good_to_bad=0.5, p_bad_to_good=0.5))  # h_G = 0, h_B = 1
    dec, nxt = decide(gilbert, LinkState(), [0.0, 0.0, 0.0], 0.0, 10.0, 8)  # u_next < p: G → B
    assert dec.delivered and dec.state == "good" and nxt == LinkState("bad")
    dec, nxt = decide(gilbert, nxt, [0.0, 0.999, 0.9], 1.0, 10.0, 8)  # lost in B, stays (u >= r)
    assert dec.reason == "loss" and dec.state == "bad" and nxt.markov == "bad"
    dec, nxt = decide(gilbert, nxt, [0.0, 0.999, 0.1], 2.0, 10.0, 8)  # lost in B, then B → G
    assert dec.reason == "loss" and dec.state == "bad" and nxt.markov == "good"
    # a stateless model carries the state unchanged and reports "none"
    dec, same = decide(PRESETS["short_range_fast_v1"], LinkState(), [0.0, 0.0, 0.0], 0.0, 10.0, 8)
    assert dec.state == "none" and dec.reason == "loss" and same == LinkState()


def test_common_random_numbers_across_variants() -> None:
    """Same draws: no medium state ≡ GE; equal per-state loss ≡ Bernoulli; more loss never delivers more."""
    ge = LinkModel(loss=BURSTY_GE)
    three = LinkModel(
        loss=ThreeState(
            p_good_to_medium=0.0, p_good_to_bad=1 / 12, p_medium_to_good=0.5, p_medium_to_bad=0.0,
            p_bad_to_good=1 / 3, p_bad_to_medium=0.0, loss_in_good=0.01, loss_in_medium=0.5, loss_in_bad=1.0,
        )
    )  # fmt: skip
    assert _run(ge, 3000, 11) == _run(three, 3000, 11)
    flat = LinkModel(loss=GilbertElliott(0.2, 0.3, loss_in_good=0.15, loss_in_bad=0.15))
    a = [d.delivered for d in _run(flat, 3000, 12)]
    assert a == [d.delivered for d in _run(LinkModel(loss=Bernoulli(0.15)), 3000, 12)]
    lo = [d.delivered for d in _run(LinkModel(loss=Bernoulli(0.10)), 3000, 12)]
    assert all(x or not y for x, y in zip(lo, a, strict=True))  # delivered at 15 % ⇒ delivered at 10 %


# --------------------------------------------------------------------------------------------------
# loss statistics on fixed seeds


def test_bernoulli_loss_rate_and_bursts() -> None:
    p, n = 0.2, 20_000
    lost = np.array([not d.delivered for d in _run(LinkModel(loss=Bernoulli(p)), n, 1)])
    assert abs(lost.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    b = _bursts(lost)
    assert mean_burst_length(Bernoulli(p)) == pytest.approx(1 / (1 - p))  # 1.25 (docs/channels.md §7.1)
    assert abs(b.mean() - 1 / (1 - p)) < 4 * math.sqrt(p) / (1 - p) / math.sqrt(len(b))  # geometric sd


@pytest.mark.parametrize(
    ("ge", "loss", "burst"),
    [
        (BURSTY_GE, 0.208, 2.8392),  # bursty_shallow_v1: h_G = 0.01
        (GilbertElliott(p_good_to_bad=1 / 12, p_bad_to_good=1 / 3), 0.2, 3.0),  # Gilbert case, §7.2 example
    ],
)
def test_gilbert_elliott_loss_and_burst_length(ge: GilbertElliott, loss: float, burst: float) -> None:
    assert stationary_loss(ge) == pytest.approx(loss, abs=1e-12)
    assert mean_burst_length(ge) == pytest.approx(burst, abs=1e-4)
    P = np.array([[1 - ge.p_good_to_bad, ge.p_good_to_bad], [ge.p_bad_to_good, 1 - ge.p_bad_to_good]])
    pi, h = stationary_distribution(ge), np.array([ge.loss_in_good, ge.loss_in_bad])
    np.testing.assert_allclose(pi, _left_eigvec(P), atol=1e-14)
    # the same mean from the burst-length distribution: first loss ~ α, continue w.p. Q = P·diag(h)
    alpha = (pi * (1 - h)) @ P * h
    alpha /= alpha.sum()
    Q = P * h
    N = np.linalg.inv(np.eye(2) - Q)
    mean_b = float(alpha @ N @ np.ones(2))
    sd_b = math.sqrt(float(alpha @ (2 * N @ N - N) @ np.ones(2)) - mean_b**2)
    assert mean_b == pytest.approx(mean_burst_length(ge), rel=1e-12)

    n = 200_000
    lost = np.array([not d.delivered for d in _run(LinkModel(loss=ge), n, 2024)])
    sigma = math.sqrt(loss * (1 - loss) + _asymptotic_var(P, pi, h) - pi @ (h - pi @ h) ** 2)
    assert abs(lost.mean() - loss) < 4 * sigma / math.sqrt(n), (lost.mean(), loss)
    b = _bursts(lost)
    assert abs(b.mean() - mean_b) < 4 * sd_b / math.sqrt(len(b)), (b.mean(), mean_b)


def test_three_state_stationary_distribution_and_loss() -> None:
    P = DESERT3.transition_matrix()
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-15)
    pi = stationary_distribution(DESERT3)
    np.testing.assert_allclose(pi, _left_eigvec(P), atol=1e-12)
    np.testing.assert_allclose(pi, [0.355, 0.326, 0.319], atol=5e-4)  # docs/channels.md §7.3
    np.testing.assert_allclose(1 / (1 - np.diag(P)), [2.5, 2.0, 1.5625])  # mean sojourns, steps

    n = 100_000
    dec = _run(LinkModel(loss=DESERT3), n, 99)
    states = np.array([{"good": 0, "medium": 1, "bad": 2}[d.state] for d in dec])
    for k in range(3):
        f = (np.arange(3) == k).astype(float)
        tol = 4 * math.sqrt(_asymptotic_var(P, pi, f) / n)
        assert abs((states == k).mean() - pi[k]) < tol, (k, (states == k).mean(), pi[k])
    # each row of P: the moves out of a state are i.i.d. given the visits (binomial, 4 sigma)
    counts = np.zeros((3, 3))
    np.add.at(counts, (states[:-1], states[1:]), 1)
    visits = counts.sum(axis=1, keepdims=True)
    assert np.all(np.abs(counts / visits - P) < 4 * np.sqrt(P * (1 - P) / visits)), counts / visits
    # per-state loss from DESERT's BERs at 32 B: PER 0.45 / 0.56 / 1.0, stationary loss 0.66
    per = [per_from_ber(ber, 32) for ber in (0.00235, 0.0032, 0.3)]
    np.testing.assert_allclose(per, [0.45, 0.56, 1.0], atol=5e-3)
    np.testing.assert_allclose([per_from_ber(b, 64) for b in (0.00235, 0.0032)], [0.70, 0.81], atol=5e-3)
    lossy = dataclasses.replace(DESERT3, loss_in_good=per[0], loss_in_medium=per[1], loss_in_bad=per[2])
    assert stationary_loss(lossy) == pytest.approx(0.66, abs=5e-3)
    h = np.array(per)
    lost = np.array([not d.delivered for d in _run(LinkModel(loss=lossy), n, 100)])
    L = stationary_loss(lossy)
    sigma = math.sqrt(L * (1 - L) + _asymptotic_var(P, pi, h) - pi @ (h - pi @ h) ** 2)
    assert abs(lost.mean() - L) < 4 * sigma / math.sqrt(n)
    # the 2-state variant: π_B = 0.556, loss 0.76 at 32 B
    two = GilbertElliott(0.3, 0.24, loss_in_good=per[0], loss_in_bad=per[2])
    assert stationary_distribution(two)[1] == pytest.approx(0.556, abs=5e-4)
    assert stationary_loss(two) == pytest.approx(0.76, abs=5e-3)


# --------------------------------------------------------------------------------------------------
# randomness and purity


def test_link_rng_streams_per_directed_link() -> None:
    a = link_rng(42, 1, 2).random(8)
    np.testing.assert_array_equal(a, link_rng(42, 1, 2).random(8))
    others = [link_rng(42, 2, 1), link_rng(42, 1, 3), link_rng(42, 0, 2), link_rng(43, 1, 2)]
    for g in others:
        assert not np.array_equal(a, g.random(8))
    # independent of how many other links exist or were drawn from first
    for s in range(10):
        for d in range(10):
            link_rng(42, s, d).random(100)
    np.testing.assert_array_equal(a, link_rng(42, 1, 2).random(8))
    tree = np.random.SeedSequence(42).spawn(2)[1].spawn(3)[2]  # "spawned by (src, dst)"
    np.testing.assert_array_equal(a, np.random.default_rng(tree).random(8))
    u = draws(link_rng(0, 0, 1))
    assert u.shape == (DRAWS_PER_MESSAGE,) == (3,) and np.all((u >= 0) & (u < 1))


def test_decide_is_pure() -> None:
    for name, model in PRESETS.items():
        for state in (LinkState(), LinkState("bad")):
            u = np.array([0.3, 0.6, 0.01])
            args = (model, state, u, 12.5, 900.0, 24, (Outage(50.0, 60.0),))
            first, second = decide(*args), decide(*args)
            assert first == second, name
            assert state == LinkState(state.markov) and np.array_equal(u, [0.3, 0.6, 0.01])
    with pytest.raises(dataclasses.FrozenInstanceError):
        LinkState().markov = "bad"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        PRESETS["short_range_fast_v1"].range_m = 5.0  # type: ignore[misc]


# --------------------------------------------------------------------------------------------------
# validation


INVALID: list[tuple[str, Callable[[], object]]] = [
    ("sound_speed_mps", lambda: LinkModel(sound_speed_mps=343.0)),
    ("sound_speed_mps", lambda: LinkModel(sound_speed_mps=1399.9)),
    ("sound_speed_mps", lambda: LinkModel(sound_speed_mps=15000.0)),
    ("sound_speed_mps", lambda: LinkModel(sound_speed_mps=0.0, allow_air=True)),
    ("sound_speed_mps", lambda: LinkModel(sound_speed_mps=math.nan)),
    ("latency_s", lambda: LinkModel(latency_s=-0.1)),
    ("latency_s", lambda: LinkModel(latency_s=math.inf)),
    ("preamble_s", lambda: LinkModel(preamble_s=-1e-3)),
    ("jitter_s", lambda: LinkModel(jitter_s=-0.01)),
    ("header_bytes", lambda: LinkModel(header_bytes=-1)),
    ("header_bytes", lambda: LinkModel(header_bytes=2.5)),  # type: ignore[arg-type]
    ("bitrate_bps", lambda: LinkModel(bitrate_bps=0.0)),
    ("range_m", lambda: LinkModel(range_m=-5.0)),
    ("max_frame_bytes", lambda: LinkModel(header_bytes=8, max_frame_bytes=8)),
    ("loss", lambda: LinkModel(loss=0.1)),  # type: ignore[arg-type]
    ("allow_air", lambda: LinkModel(allow_air=1)),  # type: ignore[arg-type]
    ("drop_prob", lambda: Bernoulli(1.5)),
    ("drop_prob", lambda: Bernoulli(-0.1)),
    ("p_good_to_bad", lambda: GilbertElliott(p_good_to_bad=1.2, p_bad_to_good=0.3)),
    ("p_bad_to_good", lambda: GilbertElliott(p_good_to_bad=0.2, p_bad_to_good=-0.3)),
    ("loss_in_good", lambda: GilbertElliott(0.1, 0.3, loss_in_good=2.0)),
    ("loss_in_bad", lambda: GilbertElliott(0.1, 0.3, loss_in_bad=math.nan)),
    ("p_good_to_bad + p_bad_to_good", lambda: GilbertElliott(0.0, 0.0)),
    ("p_good_to_medium + p_good_to_bad", lambda: dataclasses.replace(DESERT3, p_good_to_medium=0.8)),
    ("p_bad_to_good + p_bad_to_medium", lambda: dataclasses.replace(DESERT3, p_bad_to_medium=0.9)),
    ("loss_in_medium", lambda: dataclasses.replace(DESERT3, loss_in_medium=1.01)),
    ("p_medium_to_bad", lambda: dataclasses.replace(DESERT3, p_medium_to_bad=-0.1)),
    ("d50_m", lambda: RangeLoss(d50_m=-1.0, width_m=10.0)),
    ("width_m", lambda: RangeLoss(d50_m=5000.0)),
    ("comm_range_m", lambda: RangeLoss(comm_range_m=0.0)),
    ("comm_range_m <= detection_range_m", lambda: RangeLoss(comm_range_m=3000.0, detection_range_m=2000.0)),
    ("base", lambda: RangeLoss(base=RangeLoss())),  # type: ignore[arg-type]
    ("t_end_s", lambda: Outage(5.0, 5.0)),
    ("t_start_s", lambda: Outage(math.nan, 5.0)),
    ("markov", lambda: LinkState("ugly")),  # type: ignore[arg-type]
    ("seed", lambda: link_rng(-1, 0, 1)),
    ("dst", lambda: link_rng(0, 0, 2**32)),
    ("frame_bytes", lambda: per_from_ber(0.01, -3)),
    ("draws", lambda: decide(LinkModel(), LinkState(), [0.1, 0.2], 0.0, 1.0, 8)),
    ("draws", lambda: decide(LinkModel(), LinkState(), [0.1, 1.0, 0.2], 0.0, 1.0, 8)),
    ("jitter_draw", lambda: decide(LinkModel(), LinkState(), [-0.1, 0.5, 0.2], 0.0, 1.0, 8)),
    ("distance_m", lambda: decide(LinkModel(), LinkState(), [0.1, 0.5, 0.2], 0.0, -1.0, 8)),
    ("t_send_s", lambda: decide(LinkModel(), LinkState(), [0.1, 0.5, 0.2], math.inf, 1.0, 8)),
    ("payload_bytes", lambda: delay_s(LinkModel(), 1.0, -8, 0.0)),
    ("max_frame_bytes", lambda: min_delay_s(LinkModel(header_bytes=8, max_frame_bytes=32), 25)),  # 33 > 32 B
    ("frames_per_packet", lambda: LinkModel(bitrate_bps=80.0, frame_bytes=32, frames_per_packet=0)),
    ("frame_bytes", lambda: LinkModel(frame_bytes=32)),  # frames need a finite bit rate
    ("state", lambda: decide(LinkModel(loss=BURSTY_GE), LinkState("medium"), [0.1, 0.5, 0.2], 0.0, 1.0, 8)),
]


@pytest.mark.parametrize(
    ("field_name", "make"), INVALID, ids=[f"{i}-{f}" for i, (f, _) in enumerate(INVALID)]
)
def test_invalid_parameters_raise_naming_the_field(field_name: str, make: Callable[[], object]) -> None:
    with pytest.raises(ValueError, match=field_name.replace("+", r"\+")):
        make()


def test_air_and_ideal_sound_speeds_only_when_asked() -> None:
    assert LinkModel(sound_speed_mps=343.0, allow_air=True).sound_speed_mps == 343.0
    assert LinkModel(sound_speed_mps=1400.0).sound_speed_mps == 1400.0  # gz-sim's example value
    assert LinkModel(sound_speed_mps=math.inf).sound_speed_mps == math.inf
    with pytest.raises(ValueError, match="allow_air=True"):
        LinkModel(sound_speed_mps=343.0)


# --------------------------------------------------------------------------------------------------
# presets (docs/channels.md §10)


def test_presets_match_channels_md() -> None:
    assert set(PRESETS) == set(PRESET_BASIS) == {
        "ideal_v1", "short_range_fast_v1", "micromodem_fsk_v1", "micromodem_psk_v1", "bursty_shallow_v1",
    }  # fmt: skip
    ideal = PRESETS["ideal_v1"]
    assert ideal.loss == NoLoss() and ideal.range_m == math.inf and ideal.bitrate_bps == math.inf
    assert min_delay_s(ideal, 24) == 0.0 and stationary_loss(ideal, 1e6) == 0.0

    s = PRESETS["short_range_fast_v1"]
    assert (s.sound_speed_mps, s.range_m, s.bitrate_bps, s.header_bytes, s.preamble_s) == (
        1500.0, 1000.0, 4800.0, 8, 0.005,
    )  # fmt: skip
    assert s.loss == Bernoulli(0.01) and stationary_loss(s) == pytest.approx(0.01)
    assert serialization_s(s, 24) == pytest.approx(0.053, abs=5e-4)
    # the TDMA slot of §10: 0.005 + 0.053 + 0.667 + 0.25 guard fits in 1 s
    assert delay_s(s, 1000.0, 24, 0.0) + 0.25 == pytest.approx(0.975, abs=1e-3)
    assert stationary_loss(s, 1000.5) == 1.0

    m = PRESETS["micromodem_fsk_v1"]
    assert (m.sound_speed_mps, m.bitrate_bps, m.header_bytes, m.frame_bytes, m.frames_per_packet) == (
        1500.0, 80.0, 8, 32, 1,
    )  # fmt: skip
    assert m.payload_bytes == 16 and m.packet_overhead_s == 0.0
    assert m.loss == RangeLoss(d50_m=5000.0, width_m=250.0, base=Bernoulli(0.10))
    assert min_delay_s(m, 24) == pytest.approx(3.2)  # 8 + 24 = 32 B: exactly one frame
    assert min_delay_s(m, 25) == pytest.approx(6.4)  # 33 B: two frames, one per packet
    assert delay_s(m, 5000.0, 16, 0.0) - min_delay_s(m, 16) == pytest.approx(10 / 3)
    assert stationary_loss(m, 0.0) == pytest.approx(0.10, abs=1e-8)
    assert stationary_loss(m, 5000.0) == pytest.approx(1 - 0.5 * 0.9)

    b = PRESETS["bursty_shallow_v1"]
    assert (b.sound_speed_mps, b.bitrate_bps, b.header_bytes) == (1500.0, 2400.0, 8)
    assert isinstance(b.loss, RangeLoss)
    assert (b.loss.comm_range_m, b.loss.detection_range_m, b.loss.interference_range_m) == (2000, 2500, 3000)
    assert b.loss.base == BURSTY_GE
    assert stationary_loss(b) == pytest.approx(0.208, abs=1e-12)
    assert mean_burst_length(b) == pytest.approx(2.8, abs=0.05)
    assert mean_burst_length(b, 2500.0) == math.inf and stationary_loss(b, 2500.0) == 1.0
    assert mean_burst_length(NoLoss()) == 0.0


def test_micromodem_airtimes_from_the_published_frames() -> None:
    """By hand from docs/channels.md §10. FSK (rate 0): 80 bps, one 32 B frame per packet, no
    overhead. PSK: 5000 bps, 8 frames of 64 B per packet, a full packet 3 s with its probe, so
    2.1808 s of overhead per packet and 0.1024 s per frame."""
    fsk, psk = PRESETS["micromodem_fsk_v1"], PRESETS["micromodem_psk_v1"]
    assert airtime_s(fsk, 16) == pytest.approx(32 * 8 / 80)  # s_i packed: 24 B, one frame padded to 32 B
    assert airtime_s(fsk, 40) == pytest.approx(2 * 3.2)  # the encoded 40 B: 48 B, two frames, two packets
    assert packet_s(fsk) == pytest.approx(3.2)
    overhead = 3.0 - 8 * 64 * 8 / 5000
    assert psk.packet_overhead_s == pytest.approx(overhead) and packet_s(psk) == pytest.approx(3.0)
    assert airtime_s(psk, 16) == pytest.approx(overhead + 64 * 8 / 5000)  # 2.2832 s: the probe dominates
    assert (frames(psk, 8 * 64 - 8), packets(psk, 8 * 64 - 8)) == (8, 1)
    assert airtime_s(psk, 8 * 64 - 8) == pytest.approx(3.0)  # a full packet
    assert (frames(psk, 8 * 64 - 7), packets(psk, 8 * 64 - 7)) == (9, 2)
    assert airtime_s(psk, 8 * 64 - 7) == pytest.approx(2 * overhead + 9 * 64 * 8 / 5000)
    assert delay_s(psk, 1500.0, 16, 0.0) == pytest.approx(airtime_s(psk, 16) + 1.0)  # + 1500 m at 1500 m/s
    short = PRESETS["short_range_fast_v1"]  # no frames: preamble + bits over the bit rate, as before
    assert (frames(short, 40), packets(short, 40)) == (0, 0)
    assert airtime_s(short, 40) == 0.005 + 48 * 8 / 4800
