"""One vehicle's run loop, shared by every engine: inbox → compiled window → recording → messages.

Not numerics: this module joins the compiled member step of ``vehicle.member`` to the channel
layer (``channel.emulation``) and the wire format. The in-process engine and the vehicle process
both drive a ``VehicleRuntime`` window by window (``run(k0, k1, send, frontier)``), so both produce
the same trajectories by construction; only the transport that carries ``send``'s bytes differs.

Per window, in this order: the channel layer decides on every message sent before the window
(``Inbox.decide``) and delivers what arrives in it (``Inbox.deliver``); the window runs compiled
(``vehicle.member.run_window``) with the leader's deliveries and the steps they arrive at; then
the messages the window produced go to ``send`` in the order they were made. No message sent
inside a window is delivered inside it (docs/design.md §5), so nothing is lost by handing
them over at its end.

Recording: rows of ``vehicle.fields.RECORDED`` every ``record_every`` steps, with the values at t_k
before the step, plus the exact per-step maxima of |τ|.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from channel.emulation import ChannelSpec, Inbox
from channel.events import ChannelEvent, Outcome
from channel.modem import Schedule
from channel.wire import PathParam
from vehicle.fields import COLUMN, FORMATION_FIELDS, ROW_FIELDS, TAU_NAMES
from vehicle.member import (
    LAYOUT,
    S_NOT_FINITE,
    SEND_FIELDS,
    SEND_POSITION,
    SEND_S,
    SEND_SEQ,
    SEND_T,
    SEND_WAITED,
    STATE_NOT_FINITE,
    MemberConfig,
    frac_init,
    member_init,
    run_window,
)
from vehicle.model import State
from vehicle.trajectory import Trajectory

STATE_FIELDS = (
    "k", "x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r", "s", "alpha_hat", "beta_hat",
    "Gh_u", "Gh_v", "Gh_w", "Gh_q", "Gh_r",
    "int_e_u", "int_e_q", "int_e_r", "phi_hat_u", "phi_hat_q", "phi_hat_r",
    "phase", "s_mid", "next_seq",
)  # fmt: skip  # a summary of the state after a window; VehicleRuntime.snapshot holds all of it
_STATE_PARTS = (
    "k",
    "x",
    "s",
    "alpha_hat",
    "beta_hat",
    "G_hat",
    "int_e",
    "phi_hat",
    "phase",
    "s_mid",
    "next_seq",
)

_STATE_AT = np.concatenate([np.arange(LAYOUT[p].start, LAYOUT[p].stop) for p in _STATE_PARTS])
"""Where ``STATE_FIELDS`` are in a member's state array, in order."""

Sender = Callable[[PathParam, tuple[float, float, float]], None]  # (message, sender position at sending, m)


class SimulationDiverged(RuntimeError):
    """A vehicle's state became NaN or infinite; the message names the vehicle and the time."""


class SampleBuffer:
    """The row buffer the compiled window writes into, and the per-step maxima of |τ|.

    ``keep="all"`` preallocates the whole run (the in-process engine returns it as the
    trajectory); ``keep="window"`` holds only the rows of the current window (a vehicle process
    publishes them and forgets them, so its memory does not grow with the length of the run).
    """

    def __init__(self, steps: int, every: int, keep: str = "all") -> None:
        if keep not in ("all", "window"):
            raise ValueError(f"keep must be 'all' or 'window', got {keep!r}")
        self.every = every
        self.fields = FORMATION_FIELDS
        self.window_only = keep == "window"
        self.rows = np.empty((0 if self.window_only else math.ceil(steps / every), ROW_FIELDS))
        self.base = 0  # row index of rows[0]
        self.tmax = np.zeros(3)

    def begin(self, k0: int, k1: int) -> None:
        """Make room for the rows of steps k0 ≤ k < k1 (``keep="window"``: only those)."""
        if not self.window_only:
            return
        i0, i1 = self.row_range(k0, k1)
        if self.rows.shape[0] < i1 - i0:
            self.rows = np.empty((i1 - i0, ROW_FIELDS))
        self.base = i0

    def row_range(self, k0: int, k1: int) -> tuple[int, int]:
        """Indices of the rows recorded for steps k0 ≤ k < k1."""
        return -(-k0 // self.every), -(-k1 // self.every)

    def window_rows(self, k0: int, k1: int) -> np.ndarray:
        """The rows recorded for steps k0 ≤ k < k1 (of the current window if ``keep="window"``)."""
        i0, i1 = self.row_range(k0, k1)
        return self.rows[i0 - self.base : i1 - self.base]

    def trajectory(self, fields: tuple[str, ...] = FORMATION_FIELDS) -> Trajectory:
        """The recorded columns named by ``fields`` (default all), each a contiguous array."""
        return Trajectory({name: np.ascontiguousarray(self.rows[:, COLUMN[name]]) for name in fields})

    def tau_abs_max(self) -> dict[str, float]:
        return dict(zip(TAU_NAMES, map(float, self.tmax), strict=True))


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
        opportunities: np.ndarray | None = None,
        modem: Schedule | None = None,
    ) -> None:
        """``opportunities``: the steps at which it may transmit (``channel.medium.opportunities``);
        default every send period. ``modem``: under periodic exchange its modem's schedule
        (``channel.modem``), whose waits and replaced messages it logs."""
        self.cfg = cfg
        self.inbox = inbox
        self.opportunities = (
            np.arange(0, steps, cfg.send_every, dtype=np.int64) if opportunities is None else opportunities
        )
        self.modem = modem
        self.state = member_init(cfg, x0, s0, inbox.latest[0].s if 0 in inbox.latest else 0.0)
        self.frac = frac_init(cfg)
        self.rec = SampleBuffer(steps, record_every, keep)
        self.who = who
        self.sent = 0  # messages handed to ``send``
        self._packed = cfg.packed()
        self._rate = cfg.agent.rate

    @property
    def k(self) -> int:
        """The step the vehicle is at (the next one it simulates)."""
        return int(self.state[LAYOUT["k"]][0])

    def state_vector(self) -> tuple[float, ...]:
        """The current state as floats named by ``STATE_FIELDS`` (sent at every window boundary)."""
        return tuple(self.state[_STATE_AT].tolist())

    def snapshot(self, frontier: tuple[int, ...]) -> dict[str, Any]:
        """Everything the vehicle's future depends on, as plain data, at the start of the window
        granted with ``frontier`` (before it runs): the member state array (plant, estimators,
        controller integrals, path phase, the leader message held), the observer's fractional
        memory (the SOE history modes, docs/fractional.md §4), the running maxima of |τ|, the count
        of messages sent, and the channel layer (``Inbox.snapshot``: held messages, random streams,
        link states). ``restore`` of it on a fresh runtime of the same setup continues bit for bit."""
        return {
            "z": self.state.astype("<f8").tobytes(), "frac": self.frac.astype("<f8").tobytes(),
            "frac_shape": list(self.frac.shape), "tmax": [float(v) for v in self.rec.tmax],
            "sent": self.sent, "inbox": self.inbox.snapshot(frontier),
        }  # fmt: skip

    def restore(self, snap: dict[str, Any]) -> None:
        """Continue from ``snapshot``; ``ValueError`` if it was not taken of a vehicle like this one."""
        z = np.frombuffer(snap["z"], dtype="<f8")
        frac = np.frombuffer(snap["frac"], dtype="<f8")
        if z.shape != self.state.shape or list(snap["frac_shape"]) != list(self.frac.shape):
            raise ValueError(
                f"{self.who}: the checkpoint holds a state of {z.size} values and a memory of "
                f"{snap['frac_shape']}, this vehicle has {self.state.size} and {list(self.frac.shape)}"
            )
        self.state[:] = z
        self.frac[:] = frac.reshape(self.frac.shape)
        self.rec.tmax[:] = [float(v) for v in snap["tmax"]]
        self.sent = int(snap["sent"])
        self.inbox.restore(snap["inbox"])

    def run(
        self, k0: int, k1: int, send: Sender, frontier: tuple[int, ...] | None = None
    ) -> list[ChannelEvent]:
        """Simulate steps k0 ≤ k < k1; every message is passed to ``send``, with this vehicle's true
        position at sending (for the receivers' channel layers). ``frontier``: the grant's, for the
        channel decision (``Inbox.decide``).

        Returns the channel layer's decisions of the window (delivered, superseded, dropped), in
        order, then the vehicle's own: each message that waited for its transmit opportunity.
        Raises ``SimulationDiverged`` when a state to record or an s to send is not finite.
        """
        if self.k != k0:
            raise RuntimeError(
                f"{self.who}: asked to run from step {k0}, but the vehicle is at step {self.k}"
            )
        rec, box, cfg = self.rec, self.inbox, self.cfg
        x = self.state[LAYOUT["x"]]
        rec.begin(k0, k1)
        box.decide(k0, (float(x[0]), float(x[1]), float(x[2])), frontier)  # every message sent before k0
        arrivals = [(k, t, s) for k, src, t, s in box.deliver(k0, k1) if src == 0]
        leader = np.array(arrivals, dtype=np.float64).reshape(-1, 3)
        opp = self.opportunities
        window_opp = box.clear_to_send(opp[np.searchsorted(opp, k0) : np.searchsorted(opp, k1)])
        sends = np.empty((len(window_opp) + 1, SEND_FIELDS))
        try:
            status, k, n = run_window(
                self.state,
                self.frac,
                k1,
                self._packed,
                leader,
                window_opp,
                rec.rows,
                rec.base,
                rec.every,
                rec.tmax,
                sends,
            )
        except (
            ArithmeticError,
            ValueError,
        ) as exc:  # interpreted kernels raise where compiled ones give inf/nan
            if isinstance(exc, ValueError) and "math domain" not in str(exc):
                raise  # a bug, not a divergence
            why = f"{type(exc).__name__}: {exc}"
            raise SimulationDiverged(
                f"{self.who}: diverged in [{k0 / self._rate:.3f}, {k1 / self._rate:.3f}) s ({why})"
            ) from None
        waited = []
        for row in sends[:n].tolist():
            seq, t, s, wait = int(row[SEND_SEQ]), row[SEND_T], row[SEND_S], row[SEND_WAITED]
            m = PathParam(cfg.index, seq, t, s)
            send(m, (row[SEND_POSITION], row[SEND_POSITION + 1], row[SEND_POSITION + 2]))
            box.transmitted(m)
            self.sent += 1
            k_sent = round(t * self._rate)
            if self.modem is not None:  # periodic: it waited for the modem, if at all
                wait = k_sent - int(self.modem.due[np.searchsorted(self.modem.sent, k_sent)])
            if wait > 0:
                waited.append(ChannelEvent(cfg.index, seq, t, k_sent, Outcome.WAITED, wait / self._rate))
        waited = self._replaced(k0, k1) + waited
        t = k / self._rate
        if status == STATE_NOT_FINITE:
            state = tuple(map(float, self.state[LAYOUT["x"]]))
            raise SimulationDiverged(f"{self.who}: diverged at t = {t:.3f} s (state not finite: {state})")
        if status == S_NOT_FINITE:
            s = float(self.state[LAYOUT["s"]][0])
            raise SimulationDiverged(f"{self.who}: diverged at t = {t:.3f} s (path parameter {s})")
        if not np.isfinite(self.state).all():  # the state a window boundary publishes, and the rest
            raise SimulationDiverged(
                f"{self.who}: diverged by t = {k1 / self._rate:.3f} s (state not finite)"
            )
        return box.drain_events() + waited

    def _replaced(self, k0: int, k1: int) -> list[ChannelEvent]:
        """The messages a newer one replaced at steps k0 ≤ k < k1 while they waited for the modem
        (``Outcome.REPLACED``: seq of the frame that carried the newest, due time, the step it was
        replaced at, how long it had waited, s)."""
        if self.modem is None:
            return []
        rep = self.modem.replaced
        rows = rep[(rep[:, 1] >= k0) & (rep[:, 1] < k1)].tolist()
        r, i = self._rate, self.cfg.index
        return [ChannelEvent(i, n, due / r, k, Outcome.REPLACED, (k - due) / r) for due, k, n in rows]


@dataclass(frozen=True)
class VehicleSetup:
    """Everything one vehicle needs to take part in a run, resolved from the scenario by the
    coordinator: the engines build their runtimes from it, and a vehicle process receives it
    from the coordinator (``vehicle.process``).

    ``prior``: every vehicle's s(0), which every vehicle knows before any message (docs/math.md
    §11); ``record_every``: steps between recorded rows; ``name``: how messages name the vehicle.
    """

    member: MemberConfig
    x0: State
    s0: float
    channel: ChannelSpec
    prior: tuple[float, ...]
    seed: int
    steps: int
    record_every: int
    name: str
    checkpoint_steps: int = 0  # a checkpoint at the start of each window holding a multiple of it (0: none)
    opportunities: np.ndarray | None = None  # the steps it may transmit at (None: every send period)
    modem: Schedule | None = None  # periodic exchange: its modem's schedule (channel.modem)
    resume: dict[str, Any] | None = None  # the checkpoint to continue from (VehicleService.checkpoint)

    @property
    def index(self) -> int:
        return self.member.index

    @property
    def heard(self) -> tuple[int, ...] | None:
        """The senders whose coordination messages this vehicle receives (``ChannelSpec.heard``);
        None when it hears every other vehicle."""
        return self.channel.heard(self.index)

    def runtime(self, keep: str = "window") -> VehicleRuntime:
        """A fresh runtime, or with ``resume`` one restored from that checkpoint; ``keep``: the rows
        of the whole run (``"all"``) or of one window."""
        inbox = Inbox(
            self.index, self.member.agent.rate, self.channel, dict(enumerate(self.prior)), seed=self.seed
        )
        rt = VehicleRuntime(
            self.member, self.x0, self.s0, inbox, self.steps, self.record_every, self.name, keep,
            self.opportunities, self.modem,
        )  # fmt: skip
        if self.resume is not None:
            rt.restore(self.resume["runtime"])
        return rt


def warm_up(own: tuple[MemberConfig, State] | None = None) -> float:
    """Compile the kernels a run calls (or load them from the disk cache); returns the seconds taken.

    One two-step window of a FOSMO vehicle on a helix compiles the whole loop: the three observers
    share its types, so it serves every scenario. Then the path and disturbance kernels that
    Python code calls directly (the scenario checks, the path plan, a member's initial state).
    ``own``: a vehicle's own configuration and initial state, to take that window with instead (a
    vehicle process: its observer arrives built in its setup, so nothing here builds an SOE kernel,
    which would import scipy).
    """
    import time

    from vehicle.agent import AgentConfig
    from vehicle.control import IsmcGains
    from vehicle.formation import FormationGains, PathPlan
    from vehicle.guidance import GuidanceGains
    from vehicle.model import Disturbance, DisturbancePhase, VehicleParams
    from vehicle.observers import Fosmo, FosmoGains
    from vehicle.paths import Helix, path_geometry, path_point, tangent_circle, with_offset

    t0 = time.perf_counter()
    rate = 1000
    dist = Disturbance([DisturbancePhase(0.0, tau_u="sin(t)")])
    if own is None:
        agent = AgentConfig(
            rate, VehicleParams(), (0.0, 0.0, 0.0), dist, GuidanceGains(), IsmcGains(),
            Fosmo(FosmoGains(), 1.0 / rate, 1.0),
        )  # fmt: skip
        cfg = MemberConfig(1, agent, PathPlan(Helix()), ((0.0, -1.0, 0.0),), 2.0, FormationGains(), 1)
        x0: State = (45.0, 0.0, 0.0, 0.0, 1.6, 1.0, 0.0, 0.0, 0.0, 0.0)
    else:
        cfg, x0 = own
    z, frac, rec = member_init(cfg, x0), frac_init(cfg), SampleBuffer(2, 1)
    arrivals = np.array([[1.0, 0.0, 0.1]])
    opp = np.arange(2, dtype=np.int64)
    run_window(z, frac, 2, cfg.packed(), arrivals, opp, rec.rows, 0, 1, rec.tmax, np.empty((3, SEND_FIELDS)))
    path = Helix().packed()
    dist(0.5)
    path_point(path, 1.0)
    path_geometry(path, 1.0)
    with_offset(tangent_circle(path, 1.0, 60.0), (0.0, 1.0, 0.0))
    return time.perf_counter() - t0
