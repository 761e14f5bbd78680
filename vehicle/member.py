"""One formation member's step: coordination (PAPER.md §7, §9) around the vehicle step of agent.py.

Pure: state in, state out, no transport (it imports neither zenoh nor msgpack). The caller
(``vehicle.runtime``) owns the inbox and the transport: it hands in the estimate of the leader's
parameter, obtained from what the channel layer delivered, and sends the message this step
returns, if any. Vehicle 0 is the
leader; it uses its own s in place of an estimate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from vehicle.agent import AgentConfig, AgentState, StepOut, agent_init, agent_step
from vehicle.formation import FormationGains, PathPlan, coordination_error, follower_speed
from vehicle.model import State, Vec3
from vehicle.paths import Path

LeaderEstimate = Callable[[Path], tuple[float, float]]  # nominal path -> (ŝ_l, age of information s)


@dataclass(frozen=True)
class MemberConfig:
    index: int  # 0 = leader
    agent: AgentConfig
    plan: PathPlan
    iotas: tuple[Vec3, ...]  # formation vector ι_i per path phase (m, path frame)
    leader_speed: float  # U_l,d, m/s
    formation: FormationGains  # follower speed law (unused by the leader)
    send_every: int  # steps between two coordination messages

    def __post_init__(self) -> None:
        phases = 1 if self.plan.switch_time is None else 2
        if len(self.iotas) != phases:
            raise ValueError(
                f"vehicle {self.index}: need {phases} formation vector(s) iota, got {len(self.iotas)}"
            )
        if self.send_every < 1:
            raise ValueError(f"vehicle {self.index}: send_every must be >= 1 step, got {self.send_every}")

    @property
    def is_leader(self) -> bool:
        return self.index == 0


@dataclass(frozen=True, slots=True)
class MemberState:
    agent: AgentState
    phase: int
    s_mid: float  # the leader's parameter at the path switch, as this member knows it
    path: Path  # this member's reference path η_r,i in the current phase
    nominal: Path  # the nominal (leader) path of the current phase
    seq: int  # next sequence number to send


class Outgoing(NamedTuple):
    """The coordination message this step sends (only s, plus its header)."""

    seq: int
    t: float  # s, time of sending
    s: float


class MemberOut(NamedTuple):
    step: StepOut
    s_leader_hat: float
    s_tilde: float
    aoi: float  # age of the leader information, s
    u_d: float


def member_init(cfg: MemberConfig, x0: State, s0: float = 0.0) -> MemberState:
    nominal = cfg.plan.nominal(0, 0.0)
    path = cfg.plan.vehicle_path(0, 0.0, cfg.iotas[0])
    return MemberState(agent_init(cfg.agent, x0, s0), 0, 0.0, path, nominal, 0)


def member_step(
    cfg: MemberConfig, st: MemberState, leader_estimate: LeaderEstimate | None
) -> tuple[MemberState, MemberOut, Outgoing | None]:
    """One control step at t_k = k / rate: switch phase if due, speed law, vehicle step, message."""
    k = st.agent.k
    t = k / cfg.agent.rate
    s = st.agent.s
    if cfg.is_leader or leader_estimate is None:
        s_hat, aoi = s, 0.0
    else:
        s_hat, aoi = leader_estimate(st.nominal)
    phase = cfg.plan.phase_at(t)
    if phase != st.phase:  # first step with t > switch_time (§9): the same s_mid anchors everyone's circle
        st = MemberState(
            st.agent, phase, s_hat, cfg.plan.vehicle_path(phase, s_hat, cfg.iotas[phase]),
            cfg.plan.nominal(phase, s_hat), st.seq,
        )  # fmt: skip
    geom = st.path.geometry(s)
    if cfg.is_leader:
        s_tilde, u_d = 0.0, cfg.leader_speed
    else:
        s_tilde = coordination_error(s_hat, s)
        rho_0 = st.nominal.geometry(s).rho if cfg.formation.law == "B" else 1.0
        u_d = follower_speed(s_tilde, cfg.leader_speed, geom.rho, rho_0, cfg.formation)
    agent, out = agent_step(cfg.agent, st.agent, geom, u_d)
    msg = None
    seq = st.seq
    if k % cfg.send_every == 0:
        msg = Outgoing(seq, t, s)
        seq += 1
    return (
        MemberState(agent, st.phase, st.s_mid, st.path, st.nominal, seq),
        MemberOut(out, s_hat, s_tilde, aoi, u_d),
        msg,
    )
