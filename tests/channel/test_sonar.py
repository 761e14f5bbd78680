"""The sonar-equation receiver as a loss model (channel.links.Sonar, docs/channels.md §8.1): its
decisions against closed forms, its combination with a state loss, its draws, the ``[channel.phy]``
keys, checkpoints, and a short run whose formation is spread beyond the PER cliff."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from channel import links, phy
from channel.emulation import ChannelSpec, Inbox
from channel.phy import PhyParams
from channel.wire import PathParam, encode, encode_position
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.scenario.spec import Scenario, ScenarioError, from_dict, to_toml
from coordinator.studies.formation.links import RunSteps, link_metrics

R = 4800.0
MODEL = links.LinkModel(preamble_s=0.005, header_bytes=8, bitrate_bps=R, loss=links.Sonar(PhyParams()))
BITS = 8 * (8 + 32)  # a 32-byte payload behind the 8-byte header


def _decide(model: links.LinkModel, n: int, d: float, seed: int = 3) -> list[links.Decision]:
    rng, state, out = links.link_rng(seed, 0, 1), links.LinkState(), []
    for i in range(n):
        dec, state = links.decide(
            model, state, links.draws(rng, links.draws_per_message(model)), 0.1 * i, d, 32
        )
        out.append(dec)
    return out


def test_a_sonar_link_takes_five_draws_and_the_others_three() -> None:
    assert links.draws_per_message(MODEL) == links.SONAR_DRAWS_PER_MESSAGE == 5
    assert links.draws_per_message(links.PRESETS["bursty_shallow_v1"]) == links.DRAWS_PER_MESSAGE == 3
    with pytest.raises(ValueError, match="exactly 5 uniforms"):
        links.decide(MODEL, links.LinkState(), [0.5, 0.5, 0.5], 0.0, 10.0, 32)
    with pytest.raises(ValueError, match=r"lie in \[0, 1\)"):
        fading = links.LinkModel(bitrate_bps=R, loss=links.Sonar(PhyParams(fading="rayleigh")))
        links.decide(fading, links.LinkState(), [0.5, 0.5, 0.5, 1.0, 0.5], 0.0, 10.0, 32)


def test_the_loss_probability_is_the_phy_per() -> None:
    d = 6700.0
    per = PhyParams().per_at(d, R, BITS)
    assert 0.3 < per < 0.7
    got = _decide(MODEL, 20_000, d)
    assert all(x.loss_prob == pytest.approx(per, rel=1e-12) for x in got)
    lost = np.mean([not x.delivered for x in got])
    assert abs(lost - per) < 6 * math.sqrt(per * (1 - per) / len(got))
    assert {x.reason for x in got} == {"delivered", "loss"}  # a PER draw is a "loss", not "range"


def test_it_combines_with_a_base_loss_as_independent_events() -> None:
    d, h = 6600.0, 0.2
    per = PhyParams().per_at(d, R, BITS)
    model = links.LinkModel(header_bytes=8, bitrate_bps=R, loss=links.Sonar(PhyParams(), links.Bernoulli(h)))
    assert _decide(model, 1, d)[0].loss_prob == pytest.approx(1 - (1 - per) * (1 - h), rel=1e-12)


def test_the_base_chain_moves_as_without_the_receiver() -> None:
    """Draws 0–2 of a Sonar message play their usual parts: the Gilbert–Elliott states follow the
    same path, and a message the chain loses stays lost with the receiver added."""
    ge = links.GilbertElliott(0.1, 0.3, loss_in_good=0.01, loss_in_bad=1.0)
    alone = links.LinkModel(header_bytes=8, bitrate_bps=R, loss=ge)
    sonar = links.LinkModel(header_bytes=8, bitrate_bps=R, loss=links.Sonar(PhyParams(), ge))
    u = links.link_rng(5, 0, 1).random((5000, 5))
    sa, ss = links.LinkState(), links.LinkState()
    for row in u:
        a, sa = links.decide(alone, sa, row[:3], 0.0, 6600.0, 32)
        s, ss = links.decide(sonar, ss, row, 0.0, 6600.0, 32)
        assert (a.state, a.t_arrive_s) == (s.state, s.t_arrive_s) and sa == ss
        assert a.delivered or not s.delivered


def test_rayleigh_fading_against_the_closed_form_of_bfsk() -> None:
    """Non-coherent BFSK, 8-bit frames, Rayleigh fading of mean Eb/N0 x: since E[exp(−a g)] =
    1/(1 + a) for g ~ exponential(1), P(delivered) = E[(1 − ½ e^{−g x/2})^8]
    = Σ_j C(8, j) (−½)^j / (1 + j x/2)."""
    p = PhyParams(modulation="fsk", fading="rayleigh")
    model = links.LinkModel(bitrate_bps=R, loss=links.Sonar(p))
    d = 5500.0
    tl = phy.transmission_loss_db(d, phy.thorp_db_per_km(25.0), 1.5)
    x = phy.ebn0(phy.snr_db(180.0, tl, phy.noise_level_db(25.0, 5000.0, 0.5, 5.0)), 5000.0, R)
    assert 20 < x < 50
    ok = sum(math.comb(8, j) * (-0.5) ** j / (1 + j * x / 2) for j in range(9))
    rng, state, n, delivered = links.link_rng(9, 1, 0), links.LinkState(), 100_000, 0
    for _ in range(n):
        dec, state = links.decide(model, state, links.draws(rng, 5), 0.0, d, 1)
        delivered += dec.delivered
    assert abs(delivered / n - ok) < 6 * math.sqrt(ok * (1 - ok) / n)
    assert PhyParams(modulation="fsk").per_at(d, R, 8) < 1e-5  # without fading nothing would be lost


def test_the_hard_cut_off_still_gives_range() -> None:
    cut = links.LinkModel(bitrate_bps=R, range_m=100.0, loss=links.Sonar(PhyParams()))
    assert {x.reason for x in _decide(cut, 50, 150.0)} == {"range"}


def test_refused_combinations() -> None:
    with pytest.raises(ValueError, match="Sonar.base must be"):
        links.Sonar(PhyParams(), links.RangeLoss())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="bitrate_bps must be finite with a Sonar loss"):
        links.LinkModel(loss=links.Sonar())
    with pytest.raises(ValueError, match="channel.budget.link_budget"):
        links.stationary_loss(MODEL)
    base = links.LinkModel(bitrate_bps=R, loss=links.Sonar(PhyParams(), links.GilbertElliott(0.1, 0.3)))
    np.testing.assert_allclose(links.stationary_distribution(base), [0.75, 0.25])


# --------------------------------------------------------------------------------------------------
# ChannelSpec and the [channel.phy] keys


def test_the_receiver_replaces_the_range_model_and_keeps_the_state_loss() -> None:
    p = PhyParams(source_level_db=170.0)
    bursty = ChannelSpec(model="acoustic", preset="bursty_shallow_v1", phy=p).link_model()
    preset = links.PRESETS["bursty_shallow_v1"]
    assert isinstance(preset.loss, links.RangeLoss)
    assert bursty.loss == links.Sonar(p, preset.loss.base)
    dropped = ChannelSpec(model="acoustic", preset="bursty_shallow_v1", drop_prob=0.05, phy=p).link_model(
        0, 1
    )
    assert dropped.loss == links.Sonar(p, links.Bernoulli(0.05))
    fast = ChannelSpec(model="acoustic", preset="short_range_fast_v1", phy=p).link_model()
    assert fast.loss == links.Sonar(p, links.Bernoulli(0.01)) and fast.range_m == 1000.0
    with pytest.raises(
        ValueError, match="ChannelSpec.phy: the sonar-equation receiver needs model = 'acoustic'"
    ):
        ChannelSpec(phy=p)
    with pytest.raises(ValueError, match="finite bitrate_bps"):
        ChannelSpec(model="acoustic", preset="ideal_v1", phy=p)
    ChannelSpec(model="acoustic", preset="ideal_v1", bitrate_bps=2400.0, phy=p)


def _raw(scenarios_dir: Path, **phy_keys: Any) -> dict[str, Any]:
    raw = tomllib.loads((scenarios_dir / "case2_bursty.toml").read_text(encoding="utf-8"))
    raw["channel"]["phy"] = phy_keys
    return raw


def test_the_phy_table_is_parsed_and_written_back(scenarios_dir: Path) -> None:
    keys = dict(frequency_khz=12.0, bandwidth_khz=4.0, source_level_db=170.0, spreading=1.7, shipping=0.2,
                wind_mps=8.0, modulation="fsk", coding_gain_db=3.0, fading="rician", rician_k=5.0,
                absorption="francois_garrison", temperature_c=12.0, salinity_ppt=34.0, depth_m=50.0,
                ph=8.1)  # fmt: skip
    sc = from_dict(_raw(scenarios_dir, **keys))
    assert sc.channel.phy == PhyParams(**keys)  # type: ignore[arg-type]
    again = from_dict(tomllib.loads(to_toml(sc)))
    assert again.channel == sc.channel
    assert from_dict(_raw(scenarios_dir)).channel.phy == PhyParams()  # an empty table: the defaults


@pytest.mark.parametrize(
    ("key", "value", "says"),
    [
        ("spreading", 3.0, "channel.phy.spreading: must lie in [1, 2], got 3.0"),
        ("bandwidth_khz", 60.0, "channel.phy.bandwidth_khz: must lie in (0, 2*frequency_khz] = (0, 50] kHz"),
        ("modulation", "qam", "channel.phy.modulation: must be one of ['bpsk', 'fsk'], got 'qam'"),
        ("wind", 5.0, "channel.phy: unknown keys ['wind']; allowed"),
    ],
)
def test_a_bad_phy_key_is_refused_in_one_line(
    scenarios_dir: Path, key: str, value: object, says: str
) -> None:
    with pytest.raises(ScenarioError) as err:
        from_dict(_raw(scenarios_dir, **{key: value}))
    assert says in str(err.value) and "\n" not in str(err.value)


# --------------------------------------------------------------------------------------------------
# checkpoints, and a whole run


def test_a_restored_inbox_decides_like_the_original() -> None:
    spec = ChannelSpec(model="acoustic", preset="bursty_shallow_v1",
                       phy=PhyParams(source_level_db=140.0, fading="rician", rician_k=3.0))  # fmt: skip

    def feed(box: Inbox, seqs: range) -> None:
        for seq in seqs:
            m = PathParam(0, seq, seq * 0.1, 0.01 * seq)
            box.on_payload(encode(m), encode_position((1900.0, 0.0, 0.0)), 0)

    a = Inbox(1, 1000, spec, {0: 0.0}, seed=4)
    feed(a, range(30))
    for k0 in range(100, 3001, 100):
        a.decide(k0, (0.0, 0.0, 0.0))
        a.deliver(k0, k0 + 100)
        a.drain_events()
    b = Inbox(1, 1000, spec, {0: 0.0}, seed=4)
    b.restore(a.snapshot((30, 0)))
    out = []
    for box in (a, b):
        feed(box, range(30, 90))
        got = []
        for k0 in range(3100, 9101, 100):
            box.decide(k0, (0.0, 0.0, 0.0))
            got.append((box.deliver(k0, k0 + 100), box.drain_events()))
        out.append((got, box.stats.delivered, box.stats.dropped))
    assert out[0] == out[1] and out[0][1] > 0 and out[0][2] > 0


def _spread(scenarios_dir: Path, offset_m: float) -> Any:
    """case2_bursty for 5 s with the followers ``offset_m`` to either side of the leader, every
    vehicle's messages judged by a 140 dB receiver (PER 1 % / 50 % / 99 % at about 1.67 / 1.96 /
    2.20 km for its 49-byte frames at 2400 bps) and no other loss."""
    raw = _raw(scenarios_dir, source_level_db=140.0)
    raw["run"].update(duration=5.0, observers=["ndo"])
    raw["channel"]["drop_prob"] = 0.0
    for v, side in zip(raw["vehicles"][1:], (-1.0, 1.0), strict=True):
        v["initial_pose"][1] = side * offset_m
        v["iota"] = [[0.0, side * offset_m, 0.0], [-5.0, side * offset_m, 0.0]]
    return from_dict(raw)


def test_a_formation_spread_beyond_the_cliff_loses_its_links(scenarios_dir: Path) -> None:
    names = ["leader", "f1", "f2"]

    def link_table(sc: Scenario, res: FormationResult) -> dict[str, dict[str, Any]]:
        aoi = {n: r.traj["aoi"] for n, r in res.vehicles.items()}
        return link_metrics(res.events, aoi, names, RunSteps(sc.run.rate, sc.run.steps))

    near_sc = _spread(scenarios_dir, 500.0)
    near = link_table(near_sc, run_formation(near_sc, "ndo"))  # 0.5 and 1 km apart
    assert all(m["delivered"] == m["sent"] > 25 for m in near.values())  # a frame every 0.165 s
    far_sc = _spread(scenarios_dir, 2500.0)  # 2.5 and 5 km apart
    runs = [run_formation(far_sc, "ndo") for _ in range(2)]
    far = link_table(far_sc, runs[0])
    assert all(
        m["delivered"] == 0 and m["dropped"]["loss"] + m["in_flight_at_end"] == m["sent"] > 25
        for m in far.values()
    )
    for name, r in runs[0].vehicles.items():  # the same scenario and seed: the same bytes
        for key, arr in r.traj.items():
            assert runs[1].vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)
