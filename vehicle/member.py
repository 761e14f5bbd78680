"""One formation member: coordination (docs/math.md §7, §9) around the vehicle step, and the window loop.

Pure and compiled: state in, state out, no transport (it imports neither zenoh nor msgpack). The
caller (``vehicle.runtime``) owns the inbox and the transport: it hands in, for a window, the
leader's messages that the channel delivers in it and the steps at which they arrive, and sends
the messages the window produced. Vehicle 0 is the leader; it uses its own s for the estimate.

A member's state is one float64 array laid out by :data:`LAYOUT` (the vehicle, its estimators,
its controller, the path phase, its paths and the leader message it holds) plus the observer's
fractional memory, a (5 × P + 6) array; :func:`run_window` advances both in place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from vehicle.agent import AgentConfig, PackedAgent, agent_step
from vehicle.compiled import inlined, kernel
from vehicle.control import IsmcState
from vehicle.fields import (
    COL_ALPHA_HAT,
    COL_AOI,
    COL_BETA_HAT,
    COL_ERROR,
    COL_G,
    COL_G_HAT,
    COL_PATH_POINT,
    COL_Q_D,
    COL_R_D,
    COL_S,
    COL_S_HAT_L,
    COL_S_TILDE,
    COL_STATE,
    COL_T,
    COL_TAU,
    COL_U_D,
)
from vehicle.formation import (
    ESTIMATES,
    PATH,
    FormationGains,
    PackedFormation,
    PathPlan,
    coordination_error,
    follower_speed,
    parameter_step,
    predict,
)
from vehicle.model import State, Vec3, disturbance_at
from vehicle.paths import Packed, path_geometry, tangent_circle, with_offset
from vehicle.trigger import PERIODIC, PackedTrigger, TriggerGains, eta_step, fires

Array = np.ndarray


def _layout(*fields: tuple[str, int]) -> dict[str, slice]:
    out, i = {}, 0
    for name, n in fields:
        out[name] = slice(i, i + n)
        i += n
    return out


LAYOUT = _layout(
    ("k", 1), ("x", 10), ("s", 1), ("alpha_hat", 1), ("beta_hat", 1),
    ("v_hat", 5), ("G_hat", 5), ("omega_hat", 5),
    ("int_e", 3), ("phi_hat", 3), ("v_d_prev", 3), ("started", 1),
    ("phase", 1), ("s_mid", 1), ("next_seq", 1), ("path", 11), ("nominal", 11),
    ("lead_t", 1), ("lead_s", 1), ("lead_hat", 1), ("own_t", 1), ("own_s", 1), ("own_hat", 1),
    ("eta", 1), ("due", 1), ("due_k", 1), ("last_tx_k", 1), ("s_check", 1),
)  # fmt: skip
"""Where each part of a member's state lives in its state array (k, phase, next_seq as floats;
``lead_hat``, ``own_hat``: with ``channel.estimate = "path"``, the estimates at step k of the
leader's last message, for a follower, and of the member's own, with a trigger)."""
STATE_SIZE = max(s.stop for s in LAYOUT.values())
_K, _X, _S, _ALPHA, _BETA, _VHAT, _GHAT, _OMEGA, _INTE, _PHI, _VDPREV, _STARTED, _PHASE, _SMID, _SEQ, \
    _PATH, _NOMINAL, _LEAD_T, _LEAD_S, _LEAD_HAT, _OWN_T, _OWN_S, _OWN_HAT, _ETA, _DUE, _DUE_K, _LAST_TX, \
    _S_CHECK = (
        s.start for s in LAYOUT.values()
    )  # fmt: skip

# What run_window reports.
OK, STATE_NOT_FINITE, S_NOT_FINITE = 0, 1, 2
SENT = ("seq", "t", "s", "x", "y", "z", "waited")
"""A row of the messages a window sends: sequence number, t (s) and s at sending, the sender's
position x, y, z (m, NED) at sending, and the steps it waited for its transmit opportunity."""
SEND_FIELDS = len(SENT)
SEND_SEQ, SEND_T, SEND_S, SEND_POSITION, SEND_WAITED = map(SENT.index, ("seq", "t", "s", "x", "waited"))
NEVER = -1.0e18  # the step of a transmission that never happened


class PackedMember(NamedTuple):
    """What :func:`run_window` takes: :class:`MemberConfig` as the plain values a kernel reads by name."""

    agent: PackedAgent
    is_leader: bool
    u_lead: float  # U_l,d, m/s
    formation: PackedFormation  # the follower speed law
    send_every: int  # steps between two coordination messages (the trigger's check period)
    base: Packed  # the base path
    has_switch: bool  # whether the path switches to a circle
    switch_time: float  # s, when it switches (inf: never)
    radius: float  # m, of the circle after the switch
    iota_circle: Vec3  # formation vector ι on the circle after the switch (m, path frame)
    estimate: int  # how ŝ_l follows from the last message: its code in vehicle.formation.ESTIMATES
    trigger: PackedTrigger  # when a message is due (vehicle.trigger)
    min_gap: int  # steps, the trigger's minimum interval between two transmissions


@dataclass(frozen=True)
class MemberConfig:
    index: int  # 0 = leader
    agent: AgentConfig
    plan: PathPlan
    iotas: tuple[Vec3, ...]  # formation vector ι_i per path phase (m, path frame)
    leader_speed: float  # U_l,d, m/s
    formation: FormationGains  # follower speed law (unused by the leader)
    send_every: int  # steps between two coordination messages (the trigger's check period)
    estimate: str = "extrapolate"  # ŝ_l between messages: one of vehicle.formation.ESTIMATES
    trigger: TriggerGains = TriggerGains()  # when a message is due (vehicle.trigger); periodic: always

    def __post_init__(self) -> None:
        phases = 1 if self.plan.switch_time is None else 2
        if len(self.iotas) != phases:
            raise ValueError(
                f"vehicle {self.index}: need {phases} formation vector(s) iota, got {len(self.iotas)}"
            )
        if self.estimate not in ESTIMATES:
            raise ValueError(
                f"vehicle {self.index}: estimate must be one of {ESTIMATES}, got {self.estimate!r}"
            )
        if self.send_every < 1:
            raise ValueError(f"vehicle {self.index}: send_every must be >= 1 step, got {self.send_every}")

    @property
    def is_leader(self) -> bool:
        return self.index == 0

    def packed(self) -> PackedMember:
        """What :func:`run_window` takes."""
        plan = self.plan
        ix, iy, iz = self.iotas[-1]
        return PackedMember(
            self.agent.packed(), self.is_leader, float(self.leader_speed), self.formation.packed(),
            int(self.send_every), plan.base.packed(), plan.switch_time is not None,
            math.inf if plan.switch_time is None else float(plan.switch_time), float(plan.circle_radius),
            (float(ix), float(iy), float(iz)), ESTIMATES.index(self.estimate), self.trigger.packed(),
            round(self.trigger.min_interval_s * self.agent.rate),
        )  # fmt: skip


def member_init(cfg: MemberConfig, x0: State, s0: float = 0.0, s_leader0: float = 0.0) -> Array:
    """The state array at k = 0: estimators at zero, v̂_r(0) = v_r(0) (docs/math.md §11), phase 0
    on the base path; ``s_leader0`` is the leader's s(0), which every member knows beforehand."""
    z = np.zeros(STATE_SIZE)
    z[LAYOUT["x"]] = x0
    z[LAYOUT["s"]] = s0
    z[LAYOUT["v_hat"]] = x0[5:10]
    base = cfg.plan.base.packed()
    ix, iy, iz = cfg.iotas[0]
    z[LAYOUT["path"]] = with_offset(base, (float(ix), float(iy), float(iz)))
    z[LAYOUT["nominal"]] = base
    z[LAYOUT["lead_s"]] = z[LAYOUT["lead_hat"]] = s_leader0
    # what every receiver holds before its first message
    z[LAYOUT["own_s"]] = z[LAYOUT["own_hat"]] = z[LAYOUT["s_check"]] = s0
    z[LAYOUT["eta"]] = cfg.trigger.eta0
    z[LAYOUT["due_k"]] = z[LAYOUT["last_tx_k"]] = NEVER
    return z


def frac_init(cfg: MemberConfig) -> Array:
    """The observer's fractional memory at k = 0."""
    return np.array(cfg.agent.observer.init((0.0,) * 5).frac.Z, dtype=np.float64)


# Tuples of floats read from a state array (float() is free when compiled; interpreted, it keeps the
# arithmetic on Python floats).
@inlined
def _t3(z: Array, i: int) -> tuple[float, float, float]:
    return (float(z[i]), float(z[i + 1]), float(z[i + 2]))


@inlined
def _t5(z: Array, i: int) -> tuple[float, float, float, float, float]:
    return (float(z[i]), float(z[i + 1]), float(z[i + 2]), float(z[i + 3]), float(z[i + 4]))


@inlined
def _t10(z: Array, i: int) -> State:
    a, b = _t5(z, i), _t5(z, i + 5)
    return (a[0], a[1], a[2], a[3], a[4], b[0], b[1], b[2], b[3], b[4])


@inlined
def _t11(z: Array, i: int) -> Packed:
    a, b = _t5(z, i), _t5(z, i + 5)
    return (a[0], a[1], a[2], a[3], a[4], b[0], b[1], b[2], b[3], b[4], float(z[i + 10]))


@inlined
def _put(z: Array, i: int, values: Any) -> None:
    for j in range(len(values)):
        z[i + j] = values[j]


@kernel
def run_window(
    z: Array, frac: Array, k1: int, cfg: PackedMember, deliveries: Array, opportunities: Array,
    rows: Array, row0: int, every: int, tmax: Array, sends: Array,
) -> tuple[int, int, int]:  # fmt: skip
    """Simulate steps k ≤ k' < k1 from the state ``z`` (at step k) and ``frac``, both in place.

    ``cfg`` is :meth:`MemberConfig.packed` (:class:`PackedMember`). ``deliveries`` (n × 3: step,
    t_sent, s) are the leader's messages that take effect in the window, in order: one with step
    ≤ k' is what the member holds at step k'. ``opportunities``: the steps of the window at which
    the vehicle may transmit (its medium access, ``channel.medium``), increasing.

    Per step (docs/math.md §7, §9): the estimate ŝ_l of the last leader message (s_m, t_m) held
    (``vehicle.formation.predict``: s_m + (U_l,d / ρ_0(s_m)) (t − t_m), s_m, or ds/dt = U_l,d / ρ_0(s)
    integrated from it, carried one RK4 step of 1/rate per step; the leader's own s for the leader); at the
    first step with t > switch time, the circle tangent to the base path at s_mid = ŝ_l; the speed
    law; the vehicle step; every send period the trigger (``vehicle.trigger``: always, for the
    periodic rule); at a transmit opportunity, a message (seq, t, s) if one is due.

    Writes a row of ``vehicle.fields.RECORDED`` (values at t_k before the step) into
    ``rows[k'/every − row0]`` for every k' divisible by ``every``, the per-step maxima of |τ| into
    ``tmax``, and the messages sent, with the sender's position and the steps the message waited
    for its opportunity since the trigger fired, into ``sends`` (rows of :data:`SENT`). Returns (status,
    step, messages written): :data:`OK`, or where the state (:data:`STATE_NOT_FINITE`, checked on
    recorded steps) or the path parameter to send (:data:`S_NOT_FINITE`) stopped being finite.
    """
    agent, u_lead, code, trig, send_every = cfg.agent, cfg.u_lead, cfg.estimate, cfg.trigger, cfg.send_every
    periodic = trig[0] == PERIODIC
    rate = agent.rate
    h = send_every / rate
    k = int(z[_K])
    x = _t10(z, _X)
    s, alpha_hat, beta_hat = float(z[_S]), float(z[_ALPHA]), float(z[_BETA])
    v_hat, G_hat, omega_hat = _t5(z, _VHAT), _t5(z, _GHAT), _t5(z, _OMEGA)
    ctrl = IsmcState(_t3(z, _INTE), _t3(z, _PHI), _t3(z, _VDPREV), z[_STARTED] != 0.0)
    phase, s_mid, seq = int(z[_PHASE]), float(z[_SMID]), int(z[_SEQ])
    path, nominal = _t11(z, _PATH), _t11(z, _NOMINAL)
    lead_t, lead_s, lead_hat = float(z[_LEAD_T]), float(z[_LEAD_S]), float(z[_LEAD_HAT])
    own_t, own_s, own_hat, eta = float(z[_OWN_T]), float(z[_OWN_S]), float(z[_OWN_HAT]), float(z[_ETA])
    due, due_k, last_tx, s_check = float(z[_DUE]), float(z[_DUE_K]), float(z[_LAST_TX]), float(z[_S_CHECK])
    n_opp = opportunities.shape[0]
    o = 0
    law_b = cfg.formation[0]
    tau_d = disturbance_at(agent.disturbance, k / rate)  # then carried from the end of each step
    scratch = np.empty((3, 5))
    n_deliv = deliveries.shape[0]
    d = 0
    n_sent = 0
    status = OK
    while k < k1:
        t = k / rate
        fresh = d < n_deliv and deliveries[d, 0] <= k
        while d < n_deliv and deliveries[d, 0] <= k:
            lead_t, lead_s = float(deliveries[d, 1]), float(deliveries[d, 2])
            d += 1
        if cfg.is_leader:
            s_hat, aoi = s, 0.0
        else:
            aoi = t - lead_t
            s_hat = predict(code, nominal, lead_s, aoi, u_lead, lead_hat, fresh)
        if cfg.has_switch and phase == 0 and t > cfg.switch_time:  # the same s_mid anchors every circle
            phase, s_mid = 1, s_hat
            nominal = tangent_circle(cfg.base, s_hat, cfg.radius)
            path = with_offset(nominal, cfg.iota_circle)
        geom = path_geometry(path, s)
        if cfg.is_leader:
            s_tilde, u_d = 0.0, u_lead
        else:
            s_tilde = coordination_error(s_hat, s)
            rho_0 = path_geometry(nominal, s).rho if law_b else 1.0
            u_d = follower_speed(s_tilde, u_lead, geom.rho, rho_0, cfg.formation)
        x_next, s_next, a_next, b_next, vh, gh, om, ctrl_next, guid, tau, G_meas, tau_d = agent_step(
            k, x, s, alpha_hat, beta_hat, v_hat, G_hat, omega_hat, frac, ctrl, geom, u_d, tau_d,
            agent, scratch,
        )  # fmt: skip
        for i in range(3):
            a = abs(tau[i])
            if a > tmax[i]:
                tmax[i] = a
        if k % every == 0:
            finite = True
            for i in range(10):
                finite = finite and math.isfinite(x_next[i])
            if not finite:
                status = STATE_NOT_FINITE
                x = x_next
                break
            r = rows[k // every - row0]
            r[COL_T] = t
            _put(r, COL_STATE, x)
            r[COL_S] = s
            _put(r, COL_ERROR, guid.e)
            _put(r, COL_PATH_POINT, geom.p)
            r[COL_ALPHA_HAT], r[COL_BETA_HAT] = alpha_hat, beta_hat
            r[COL_U_D], r[COL_Q_D], r[COL_R_D] = u_d, guid.q_d, guid.r_d
            _put(r, COL_TAU, tau)
            _put(r, COL_G, G_meas)
            _put(r, COL_G_HAT, G_hat)
            r[COL_S_HAT_L], r[COL_S_TILDE], r[COL_AOI] = s_hat, s_tilde, aoi
        if not periodic and k % send_every == 0:
            q = (s - s_check) * (s - s_check)  # the progress over the last check period, squared
            s_check = s
            if due == 0.0 and k - last_tx >= cfg.min_gap:
                e = predict(code, nominal, own_s, t - own_t, u_lead, own_hat, False) - s
                if fires(trig, t, e, q, eta):
                    due, due_k = 1.0, float(k)
                else:
                    eta = eta_step(trig, eta, e, q, h)
        if o < n_opp and opportunities[o] == k:
            o += 1
            if periodic or due != 0.0:
                if not math.isfinite(s):
                    status = S_NOT_FINITE
                    break
                m = sends[n_sent]
                m[SEND_SEQ], m[SEND_T], m[SEND_S] = seq, t, s
                _put(m, SEND_POSITION, (x[0], x[1], x[2]))
                m[SEND_WAITED] = 0.0 if periodic else k - due_k
                own_t, own_s, own_hat, last_tx, due = t, s, s, float(k), 0.0
                n_sent += 1
                seq += 1
        if code == PATH:  # the path estimates in use to step k + 1, on the nominal path of step k
            if not cfg.is_leader:
                lead_hat = parameter_step(nominal, s_hat, u_lead, 1.0 / rate)
            if not periodic:
                own_hat = parameter_step(nominal, own_hat, u_lead, 1.0 / rate)
        x, s, alpha_hat, beta_hat = x_next, s_next, a_next, b_next
        v_hat, G_hat, omega_hat, ctrl = vh, gh, om, ctrl_next
        k += 1
    z[_K] = k
    _put(z, _X, x)
    z[_S], z[_ALPHA], z[_BETA] = s, alpha_hat, beta_hat
    _put(z, _VHAT, v_hat)
    _put(z, _GHAT, G_hat)
    _put(z, _OMEGA, omega_hat)
    _put(z, _INTE, ctrl.int_e)
    _put(z, _PHI, ctrl.phi_hat)
    _put(z, _VDPREV, ctrl.v_d_prev)
    z[_STARTED] = 1.0 if ctrl.started else 0.0
    z[_PHASE], z[_SMID], z[_SEQ] = phase, s_mid, seq
    _put(z, _PATH, path)
    _put(z, _NOMINAL, nominal)
    z[_LEAD_T], z[_LEAD_S], z[_LEAD_HAT] = lead_t, lead_s, lead_hat
    z[_OWN_T], z[_OWN_S], z[_OWN_HAT], z[_ETA] = own_t, own_s, own_hat, eta
    z[_DUE], z[_DUE_K], z[_LAST_TX], z[_S_CHECK] = due, due_k, last_tx, s_check
    return status, k, n_sent
