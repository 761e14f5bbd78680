"""One vehicle serving the lockstep clock over a transport: the same code in a vehicle process and
in the in-process engine (docs/design.md §3–§5).

The service subscribes to the clock, the control key, the coordinator's liveliness and the path
parameters of the vehicles it hears (every other's, or with ``channel.listen = "leader"`` the
leader's alone), then declares its own liveliness token (which means "ready"), and serves grants:

* a grant (w, k0, k1, frontier) is simulated once the inbox holds ``frontier[j]`` messages of
  every other sender j it hears (docs/design.md §5), so no result depends on the transport's timing;
* the window's coordination messages go out on ``auv/<i>/s``; then its recorded rows on
  ``auv/<i>/telemetry``, its channel decisions on ``auv/<i>/events`` and an ack on ``auv/<i>/ack``
  (all three bulk: the ack never overtakes its telemetry); a repeated grant is answered with the
  same ack, without simulating again.

Every message it publishes carries the run's authentication tag, and every message it reads must
carry one (``channel.auth``): anything else (garbage, a forgery, a replay, a payload too large, a
message naming another sender than its key) is counted by reason, reported in each telemetry block,
and dropped, in the transport's receive thread, so that a flood never reaches the main loop. A
state or path parameter that is no longer finite stops the vehicle: it reports why on
``auv/<i>/status`` and ends with ``EXIT_FAILED``; the coordinator decides whether the others go on
(``run.on_vehicle_loss``). So does an exception inside its handling of a message (a window that
raises, say): the reason is the exception (``raised``), kept in ``error``, and the vehicle alone
stops, in a vehicle process as in the in-process engine.

The service ends (``exit`` is set and it undeclares everything) when the coordinator says stop or
abort, when the coordinator's liveliness token goes, or when it fails. It never blocks and never
starts a thread: its callbacks run wherever the caller delivers them (``open``'s ``deliver``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from channel import auth, keys, wire
from channel.transport import Declared, Sealed, Transport
from vehicle.runtime import SimulationDiverged, VehicleRuntime, VehicleSetup

EXIT_OK, EXIT_LOST_COORDINATOR, EXIT_ABORTED, EXIT_FAILED = 0, 3, 4, 5

Deliver = Callable[[Callable[..., None]], Callable[..., None]]


def checkpoint_due(k0: int, k1: int, every: int) -> bool:
    """Whether window [k0, k1) starts with a checkpoint: it holds a multiple of ``every`` steps > 0
    (so each multiple is covered by exactly one window, wherever the run started; 0: never)."""
    return every > 0 and k0 > 0 and -(-k0 // every) * every < k1


def raised(exc: Exception) -> str:
    """Why a vehicle whose handling of a message raised ``exc`` stopped."""
    return f"raised {type(exc).__name__}: {exc}"


def sender_of(key: str) -> int | None:
    """The vehicle index of ``shoal/<run>/auv/<i>/s``."""
    chunk = key.rsplit("/", 2)[-2]
    return int(chunk) if chunk.isdigit() else None


class VehicleService:
    """Vehicle ``index`` of run ``run_id`` on ``bus``, with the run's message ``key``.

    ``on_failure(why)`` is called when the vehicle stops itself, before it reports on ``status``
    (the vehicle process prints it, so that its log says why even if the report is lost).
    """

    def __init__(
        self,
        rt: VehicleRuntime,
        index: int,
        run_id: str,
        bus: Transport,
        key: bytes | None,
        on_failure: Callable[[str], None] | None = None,
        checkpoint_steps: int = 0,
        resume: dict[str, Any] | None = None,
        heard: tuple[int, ...] | None = None,
    ) -> None:
        """``heard``: the senders whose coordination messages it subscribes to and waits for
        (``ChannelSpec.heard``); None: every vehicle's."""
        self.rt, self.index, self.run_id, self.bus = rt, index, run_id, bus
        self.heard = heard
        self.verifier = auth.Verifier(key)
        self.checkpoint_steps = checkpoint_steps
        self._out = Sealed(bus, auth.Signer(key))
        self._on_failure = on_failure
        self.exit: int | None = None  # the exit status once the service has ended
        self.why = ""
        self.error: Exception | None = None  # what its handling of a message raised, if it did
        self._declared: list[Declared] = []
        self._last_ack: wire.Ack | None = None  # a repeated grant can only be for the last window acked
        self._pending: dict[int, wire.Grant] = {}
        self._next_w = 0
        self._short_w = -1  # the grant whose senders still short _short holds: (sender, count needed)
        self._short: list[tuple[int, int]] = []
        self._coordinator_seen = False
        self._n_fields = len(rt.rec.fields)
        if resume is not None:  # rt is restored from it already (VehicleSetup.runtime)
            self._next_w = int(resume["w"])
            self.verifier.rejected.update({str(r): int(n) for r, n in resume["rejected"].items()})

    @classmethod
    def of(
        cls,
        setup: VehicleSetup,
        run_id: str,
        bus: Transport,
        key: bytes | None,
        on_failure: Callable[[str], None] | None = None,
    ) -> VehicleService:
        """The service of the vehicle of ``setup`` (restored from ``setup.resume`` if it has one)."""
        return cls(
            setup.runtime(), setup.index, run_id, bus, key, on_failure, setup.checkpoint_steps, setup.resume,
            setup.heard,
        )  # fmt: skip

    def open(self, deliver: Deliver = lambda f: f) -> None:
        """Subscribe, then declare the liveliness token. Every callback goes through ``deliver``:
        a process queues it for its main thread, the in-process engine calls it as the bus delivers."""
        r, bus, door, guard = self.run_id, self.bus, self._door, self._guard
        path_params = door(wire.MAX_MESSAGE_BYTES, deliver(guard(self.on_path_param)))
        command = door(wire.MAX_COMMAND_BYTES, deliver(guard(self.on_command)))
        self._declared = [
            bus.subscribe(keys.clock(r), command),
            bus.subscribe(keys.control(r), command),
            bus.subscribe_presence(keys.alive(r, "coordinator"), deliver(guard(self.on_coordinator))),
        ]
        if self.heard is None:
            self._declared.append(bus.subscribe(keys.all_path_params(r), path_params))
        else:  # one subscription per sender heard: the others' messages never reach this process
            self._declared += [bus.subscribe(keys.path_param(r, j), path_params) for j in self.heard]
        self._declared.append(bus.declare_token(keys.alive(r, "auv", self.index)))  # last: "ready"

    def close(self) -> None:
        """Undeclare the token first (the coordinator sees the vehicle go), then the subscriptions."""
        for d in reversed(self._declared):
            d.undeclare()
        self._declared.clear()

    def _end(self, status: int, why: str) -> None:
        if self.exit is None:
            self.exit, self.why = status, why
            self.close()

    def fail(self, why: str) -> None:
        """Stop this vehicle alone for ``why``: say so (``on_failure``), report it on ``status`` and
        end with ``EXIT_FAILED`` (nothing once it has ended)."""
        if self.exit is not None:
            return
        if self._on_failure is not None:
            self._on_failure(why)
        self._out.put(keys.status(self.run_id, self.index), wire.encode_runtime(wire.Control("abort", why)))
        self._end(EXIT_FAILED, why)

    def _guard(self, handler: Callable[..., None]) -> Callable[..., None]:
        """``handler`` with whatever ``Exception`` it raises stopping this vehicle alone (``fail``),
        the exception kept in ``error``."""

        def guarded(*args: Any) -> None:
            try:
                handler(*args)
            except Exception as exc:
                if self.exit is None:
                    self.error = exc
                    self.fail(raised(exc))

        return guarded

    def _door(self, limit: int, then: Callable[[str, bytes, bytes], None]) -> Callable[..., None]:
        """A subscription callback that opens every message where it arrives (in the transport's
        receive thread: ``channel.flood``) and hands on only the authentic ones, with their extra
        bytes; whatever fails is counted by reason and never reaches the main loop."""
        verifier = self.verifier

        def receive(key: str, payload: bytes, attachment: bytes | None) -> None:
            try:
                extra = verifier.open(key, payload, attachment, limit)
            except auth.Rejected:
                return
            then(key, payload, extra)

        return receive

    def on_path_param(self, key: str, payload: bytes, extra: bytes) -> None:
        """An authentic coordination message; ``extra``: the sender's position (``wire``)."""
        if self.exit is not None:
            return
        self.rt.inbox.on_payload(payload, extra or None, sender_of(key))
        self._serve()

    def on_coordinator(self, _key: str, alive: bool) -> None:
        if alive:
            self._coordinator_seen = True
        elif self._coordinator_seen:
            self._end(EXIT_LOST_COORDINATOR, "the coordinator's liveliness token went")

    def on_command(self, key: str, payload: bytes, extra: bytes) -> None:
        """An authentic grant or control command."""
        if self.exit is not None:
            return
        try:
            msg = wire.decode_runtime(payload)
        except wire.WireError:
            self.verifier.count(auth.MALFORMED)
            return
        if isinstance(msg, wire.Control):
            self._end(EXIT_OK if msg.cmd == "stop" else EXIT_ABORTED, msg.why)
        elif isinstance(msg, wire.Grant):
            if self._last_ack is not None and msg.w == self._last_ack.w:  # a resend: answer again
                self._put(keys.ack, self._last_ack)
            elif msg.w >= self._next_w:
                self._pending[msg.w] = msg
            self._serve()

    def _holds(self, g: wire.Grant) -> bool:
        """Whether the inbox holds ``g.frontier[j]`` messages of every other sender j it hears. The senders
        still short are kept per grant and dropped as they fill, so a check costs O(1) however
        many vehicles there are, rather than O(N) for each of the N − 1 messages of a window."""
        if self._short_w != g.w:
            self._short_w = g.w
            heard = range(len(g.frontier)) if self.heard is None else self.heard
            need = g.frontier
            self._short = [(j, need[j]) for j in heard if j != self.index and j < len(need) and need[j] > 0]
        got, short = self.rt.inbox.stats.received_from, self._short
        while short and got.get(short[-1][0], 0) >= short[-1][1]:
            short.pop()
        return not short

    def _serve(self) -> None:
        """Simulate every granted window whose inputs are complete, in order."""
        while (
            self.exit is None and self._next_w in self._pending and self._holds(self._pending[self._next_w])
        ):
            self._window(self._pending.pop(self._next_w))

    def checkpoint(self, g: wire.Grant) -> dict[str, Any]:
        """The state from which a resumed run serves grant ``g`` (before it is simulated): the
        runtime's (``VehicleRuntime.snapshot``), the window and what was refused so far."""
        return {"w": g.w, "runtime": self.rt.snapshot(g.frontier), "rejected": self.verifier.counts()}

    def _window(self, g: wire.Grant) -> None:
        rt, i = self.rt, self.index
        s_key = keys.path_param(self.run_id, i)
        if checkpoint_due(g.k0, g.k1, self.checkpoint_steps):
            self._put(keys.checkpoint, wire.Checkpoint(i, g.w, g.k0, self.checkpoint(g)))

        def send(m: wire.PathParam, pos: tuple[float, float, float]) -> None:
            self._out.put(s_key, wire.encode(m), wire.encode_position(pos))

        try:
            decided = rt.run(g.k0, g.k1, send, g.frontier)
        except SimulationDiverged as exc:
            self.fail(str(exc))
            return
        rows = np.ascontiguousarray(rt.rec.window_rows(g.k0, g.k1), dtype="<f8").tobytes()
        tmax = rt.rec.tmax
        self._put(keys.telemetry, wire.Telemetry(
            i, g.w, g.k0, g.k1, self._n_fields, rows, (tmax[0], tmax[1], tmax[2]), rt.state_vector(),
            self.rejections(),
        ))  # fmt: skip
        events = tuple((e.src, e.seq, e.t_sent, e.step, e.outcome, e.delay) for e in decided)
        self._put(keys.events, wire.Events(i, g.w, events))
        st = rt.inbox.stats
        self._last_ack = wire.Ack(i, g.w, rt.sent, st.delivered, st.superseded, st.invalid)
        self._put(keys.ack, self._last_ack)
        self._next_w += 1

    def _put(self, key_of: Callable[[str, int], str], msg: Any) -> None:
        """A runtime message on this vehicle's key ``key_of(run, index)``, bulk priority."""
        self._out.put(key_of(self.run_id, self.index), wire.encode_runtime(msg), bulk=True)

    def rejections(self) -> tuple[tuple[str, int], ...]:
        """Everything this vehicle dropped so far, by reason (``channel.auth.REASONS``)."""
        counts = self.verifier.counts()
        st = self.rt.inbox.stats
        for reason, n in ((auth.MALFORMED, st.invalid), (auth.WRONG_SENDER, st.wrong_sender)):
            if n:
                counts[reason] = counts.get(reason, 0) + n
        return tuple((r, counts[r]) for r in auth.REASONS if r in counts)
