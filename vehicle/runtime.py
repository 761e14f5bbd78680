"""One vehicle's run loop, shared by every engine: inbox → member step → recording → outgoing message.

Not numerics: this module joins the pure step of ``vehicle.member`` to the channel layer
(``channel.emulation``) and the wire format. The in-process engine and the vehicle process both
drive a ``VehicleRuntime`` window by window (``run(k0, k1, send)``), so both produce the same
trajectories by construction; only the transport that carries ``send``'s bytes differs.

Recording: rows of ``FIELDS`` (or ``FORMATION_FIELDS``) every ``record_every`` steps, with the
values at t_k before the step, plus the exact per-step maxima of |τ|.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from channel.emulation import ChannelEvent, Inbox
from channel.wire import PathParam
from vehicle.agent import AgentState, StepOut
from vehicle.member import MemberConfig, MemberState, member_init, member_step
from vehicle.model import State
from vehicle.paths import Path

FIELDS = (
    "t",
    "x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r",
    "s", "xe", "ye", "ze", "xf", "yf", "zf",
    "alpha_hat", "beta_hat", "u_d", "q_d", "r_d",
    "tau_X", "tau_M", "tau_N",
    "G_u", "G_v", "G_w", "G_q", "G_r",
    "Gh_u", "Gh_v", "Gh_w", "Gh_q", "Gh_r",
)  # fmt: skip
FORMATION_FIELDS = (*FIELDS, "s_hat_l", "s_tilde", "aoi")
TAU_NAMES = ("tau_X", "tau_M", "tau_N")
STATE_FIELDS = (
    "k", "x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r", "s", "alpha_hat", "beta_hat",
    "Gh_u", "Gh_v", "Gh_w", "Gh_q", "Gh_r",
    "int_e_u", "int_e_q", "int_e_r", "phi_hat_u", "phi_hat_q", "phi_hat_r",
    "phase", "s_mid", "next_seq",
)  # fmt: skip  # the vehicle's state after a window (the SOE memory of the FOSMO is not included)

Trajectory = dict[str, np.ndarray]
Sender = Callable[[PathParam, tuple[float, float, float]], None]  # (message, sender position at sending, m)


class SimulationDiverged(RuntimeError):
    """A vehicle's state became NaN or infinite; the message names the vehicle and the time."""


class Recorder:
    """Rows of ``fields``, one every ``every`` steps, plus exact per-step maxima of |τ|.

    ``keep="all"`` preallocates the whole run (the in-process engine returns it as the
    trajectory); ``keep="window"`` holds only the rows of the current window (a vehicle process
    publishes them and forgets them, so its memory does not grow with the length of the run).
    """

    def __init__(self, steps: int, every: int, fields: tuple[str, ...], keep: str = "all") -> None:
        if keep not in ("all", "window"):
            raise ValueError(f"keep must be 'all' or 'window', got {keep!r}")
        self.every = every
        self.fields = fields
        self.window_only = keep == "window"
        self.rows = np.empty((0 if self.window_only else math.ceil(steps / every), len(fields)))
        self.base = 0  # row index of rows[0]
        self.tmax = [0.0, 0.0, 0.0]

    def begin(self, k0: int, k1: int) -> None:
        """Make room for the rows of steps k0 ≤ k < k1 (``keep="window"``: only those)."""
        if not self.window_only:
            return
        i0, i1 = self.row_range(k0, k1)
        if self.rows.shape[0] < i1 - i0:
            self.rows = np.empty((i1 - i0, len(self.fields)))
        self.base = i0

    def add(
        self, k: int, prev: AgentState, nxt: AgentState, out: StepOut, extra: tuple[float, ...], who: str
    ) -> None:
        tau, tmax = out.tau, self.tmax
        for i in range(3):
            a = abs(tau[i])
            if a > tmax[i]:
                tmax[i] = a
        if k % self.every:
            return
        if not all(map(math.isfinite, nxt.x)):
            raise SimulationDiverged(f"{who}: diverged at t = {out.t:.3f} s (state not finite: {nxt.x})")
        g = out.guid
        self.rows[k // self.every - self.base] = (
            out.t, *prev.x, prev.s, *g.e, *out.geom.p, prev.alpha_hat, prev.beta_hat,
            out.u_d, g.q_d, g.r_d, *tau, *out.G_meas, *out.G_hat, *extra,
        )  # fmt: skip

    def row_range(self, k0: int, k1: int) -> tuple[int, int]:
        """Indices of the rows recorded for steps k0 ≤ k < k1."""
        return -(-k0 // self.every), -(-k1 // self.every)

    def window_rows(self, k0: int, k1: int) -> np.ndarray:
        """The rows recorded for steps k0 ≤ k < k1 (of the current window if ``keep="window"``)."""
        i0, i1 = self.row_range(k0, k1)
        return self.rows[i0 - self.base : i1 - self.base]

    def trajectory(self) -> Trajectory:
        return {name: np.ascontiguousarray(self.rows[:, i]) for i, name in enumerate(self.fields)}

    def tau_abs_max(self) -> dict[str, float]:
        return dict(zip(TAU_NAMES, self.tmax, strict=True))


class VehicleRuntime:
    """A formation member with its inbox and recorder (vehicle 0 is the leader)."""

    def __init__(
        self,
        cfg: MemberConfig,
        x0: State,
        s0: float,
        inbox: Inbox,
        steps: int,
        record_every: int,
        who: str,
        keep: str = "all",
    ) -> None:
        self.cfg = cfg
        self.state: MemberState = member_init(cfg, x0, s0)
        self.inbox = inbox
        self.rec = Recorder(steps, record_every, FORMATION_FIELDS, keep)
        self.who = who
        self.sent = 0  # messages handed to ``send``
        self._rate = cfg.agent.rate
        self._u_lead = cfg.leader_speed

    def state_vector(self) -> tuple[float, ...]:
        """The current state as floats named by ``STATE_FIELDS`` (sent at every window boundary)."""
        st = self.state
        a = st.agent
        gh = self.cfg.agent.observer.estimate(a.obs)
        return (
            float(a.k), *a.x, a.s, a.alpha_hat, a.beta_hat, *gh, *a.ctrl.int_e, *a.ctrl.phi_hat,
            float(st.phase), st.s_mid, float(st.seq),
        )  # fmt: skip

    def _leader_estimate(self, nominal: Path) -> tuple[float, float]:
        t = self.state.agent.k / self._rate
        u = self._u_lead
        return self.inbox.estimate(0, t, lambda s: u / nominal.geometry(s).rho)

    def run(
        self, k0: int, k1: int, send: Sender, frontier: tuple[int, ...] | None = None
    ) -> list[ChannelEvent]:
        """Simulate steps k0 ≤ k < k1; every message is passed to ``send`` as it is produced,
        with this vehicle's true position at sending (for the receivers' channel layers).
        ``frontier``: the grant's, for the channel decision (``Inbox.decide``).

        Returns the channel layer's decisions of the window (delivered, superseded), in order.
        Raises ``SimulationDiverged`` before a non-finite state is recorded or its s is sent.
        """
        if self.state.agent.k != k0:
            raise RuntimeError(
                f"{self.who}: asked to run from step {k0}, but the vehicle is at step {self.state.agent.k}"
            )
        estimate = None if self.cfg.is_leader else self._leader_estimate
        rec, box, cfg = self.rec, self.inbox, self.cfg
        x = self.state.agent.x
        rec.begin(k0, k1)
        box.decide(k0, (x[0], x[1], x[2]), frontier)  # every message sent before the window (DESIGN.md §5)
        k = k0
        try:
            for k in range(k0, k1):
                box.advance(k)
                prev = self.state
                st, out, msg = member_step(cfg, prev, estimate)
                self.state = st
                rec.add(k, prev.agent, st.agent, out.step, (out.s_leader_hat, out.s_tilde, out.aoi), self.who)
                if msg is not None:
                    if not math.isfinite(msg.s):
                        why = f"{self.who}: diverged at t = {msg.t:.3f} s (path parameter {msg.s})"
                        raise SimulationDiverged(why)
                    x = prev.agent.x
                    send(PathParam(cfg.index, msg.seq, msg.t, msg.s), (x[0], x[1], x[2]))
                    self.sent += 1
        except (ArithmeticError, ValueError) as exc:  # float arithmetic that left the finite range
            if isinstance(exc, ValueError) and "math domain" not in str(exc):
                raise  # a bug, not a divergence
            why = f"{type(exc).__name__}: {exc}"
            raise SimulationDiverged(f"{self.who}: diverged at t = {k / self._rate:.3f} s ({why})") from None
        if not all(map(math.isfinite, self.state_vector())):  # the state a window boundary publishes
            why = "state not finite"
            raise SimulationDiverged(f"{self.who}: diverged by t = {k1 / self._rate:.3f} s ({why})")
        return box.drain_events()
