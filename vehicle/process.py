"""One AUV as an OS process on Zenoh: the thin shell around ``vehicle.runtime`` (docs/design.md §3–§5).

The process connects as a client, declares its subscribers and publishers, then its liveliness
token (which means "ready"), and serves lockstep grants from the coordinator:

* a grant (w, k0, k1, frontier) is simulated once the inbox holds ``frontier[j]`` messages of
  every other sender j (docs/design.md §5), so no result depends on Zenoh's timing;
* during the window every coordination message is published on ``auv/<i>/s`` as it is produced;
* at the end of the window the recorded rows go out on ``auv/<i>/telemetry`` and an ack on
  ``auv/<i>/ack``; a repeated grant is answered with the same ack.

Every message it publishes carries the run's authentication tag, and every message it reads must
carry one (``channel.auth``): anything else (garbage, a forgery, a replay, a payload too large, a
message naming another sender than its key) is counted by reason, reported in each telemetry
block, and dropped. A state or path parameter that is no longer finite stops this vehicle: it
prints why, reports it on ``auv/<i>/status`` and exits 5; the coordinator decides whether the
others go on (``run.on_vehicle_loss``).

It exits when the coordinator says stop or abort, when the coordinator's liveliness token goes
away or the router disappears (within about 2 s, docs/zenoh.md §11), and on SIGTERM/SIGINT. Zenoh
callbacks only enqueue; all work happens on the main thread (docs/zenoh.md §9).
"""

from __future__ import annotations

import queue
import signal
import sys
from typing import Any

import numpy as np
import zenoh

from channel import auth, keys, wire
from channel.transport import ZenohTransport
from channel.zconfig import SealedPublisher, local_config
from vehicle.runtime import SimulationDiverged, VehicleRuntime

EXIT_OK, EXIT_ABORTED, EXIT_LOST_COORDINATOR, EXIT_FAILED = 0, 4, 3, 5
POLL_S = 0.05  # how often the main loop looks at the coordinator's health while waiting


class LostCoordinator(RuntimeError):
    pass


class Aborted(RuntimeError):
    pass


def serve(
    rt: VehicleRuntime,
    index: int,
    run_id: str,
    connect: list[str],
    user: str | None = None,
    password: str | None = None,
    key: bytes | None = None,
) -> int:
    """Run vehicle ``index`` of run ``run_id`` until stopped; returns the process exit status.
    ``key``: the run's message key (default: ``SHOAL_RUN_KEY`` from the environment)."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM → KeyboardInterrupt → close
    key = auth.key_from_env() if key is None else key
    events: Events = queue.SimpleQueue()
    try:
        with zenoh.open(local_config("client", connect=connect, user=user, password=password)) as session:
            return _serve(session, rt, index, run_id, events, key)
    except KeyboardInterrupt:
        return EXIT_ABORTED


Events = queue.SimpleQueue[tuple[str, Any]]


def _sender_of(key: str) -> int | None:
    """The vehicle index of ``shoal/<run>/auv/<i>/s``."""
    chunk = key.rsplit("/", 2)[-2]
    return int(chunk) if chunk.isdigit() else None


def rejections(verifier: auth.Verifier, rt: VehicleRuntime) -> tuple[tuple[str, int], ...]:
    """Everything this vehicle dropped so far, by reason (``channel.auth.REASONS``)."""
    counts = verifier.counts()
    st = rt.inbox.stats
    for reason, n in ((auth.MALFORMED, st.invalid), (auth.WRONG_SENDER, st.wrong_sender)):
        if n:
            counts[reason] = counts.get(reason, 0) + n
    return tuple((r, counts[r]) for r in auth.REASONS if r in counts)


def _serve(
    session: zenoh.Session, rt: VehicleRuntime, index: int, run_id: str, events: Events, key: bytes
) -> int:
    tr = ZenohTransport(session)  # coordination messages go through the Transport interface
    signer, verifier = auth.Signer(key), auth.Verifier(key)
    s_key = keys.path_param(run_id, index)
    ack_pub = SealedPublisher(session, keys.ack(run_id, index), signer, bulk=True)  # behind its telemetry
    tel_pub = SealedPublisher(session, keys.telemetry(run_id, index), signer, bulk=True)
    ev_pub = SealedPublisher(session, keys.events(run_id, index), signer, bulk=True)
    status_pub = SealedPublisher(session, keys.status(run_id, index), signer)
    coord_key = keys.alive(run_id, "coordinator")

    def on_runtime(smp: zenoh.Sample) -> None:
        att = smp.attachment
        events.put(
            ("rt", (str(smp.key_expr), smp.payload.to_bytes(), None if att is None else att.to_bytes()))
        )

    def on_alive(smp: zenoh.Sample) -> None:
        if str(smp.key_expr) == coord_key:
            events.put(("coord", smp.kind == zenoh.SampleKind.PUT))

    subs = [
        session.declare_subscriber(keys.clock(run_id), on_runtime),
        session.declare_subscriber(keys.control(run_id), on_runtime),
        session.liveliness().declare_subscriber(coord_key, on_alive, history=True),
    ]
    tr.subscribe(keys.all_path_params(run_id), lambda *sample: events.put(("s", sample)))
    token = session.liveliness().declare_token(keys.alive(run_id, "auv", index))  # last: "ready"

    def send(m: wire.PathParam, pos: tuple[float, float, float]) -> None:
        payload = wire.encode(m)
        tr.publish(s_key, payload, signer.seal(s_key, payload, wire.encode_position(pos)))

    n_fields = len(rt.rec.fields)
    last_ack: wire.Ack | None = None  # a repeated grant can only be for the last window acked
    pending: dict[int, wire.Grant] = {}
    next_w = 0
    coordinator_seen = False
    try:
        while True:
            try:
                kind, data = events.get(timeout=POLL_S)
            except queue.Empty:
                if not session.info.routers_zid():
                    raise LostCoordinator("router gone") from None
                continue
            if kind == "s":
                topic, payload, att = data
                try:
                    extra = verifier.open(topic, payload, att, wire.MAX_MESSAGE_BYTES)
                except auth.Rejected:
                    continue
                rt.inbox.on_payload(payload, extra or None, _sender_of(topic))
            elif kind == "coord":
                if data:
                    coordinator_seen = True
                elif coordinator_seen:
                    raise LostCoordinator("coordinator token deleted")
            else:
                topic, payload, att = data
                try:
                    verifier.open(topic, payload, att, wire.MAX_COMMAND_BYTES)
                    msg = wire.decode_runtime(payload)
                except auth.Rejected:
                    continue
                except wire.WireError:
                    verifier.count(auth.MALFORMED)
                    continue
                if isinstance(msg, wire.Control):
                    if msg.cmd == "stop":
                        return EXIT_OK
                    raise Aborted(msg.why)
                if isinstance(msg, wire.Grant):
                    if (
                        last_ack is not None and msg.w == last_ack.w
                    ):  # a resend: answer again, do not re-simulate
                        ack_pub.put(wire.encode_runtime(last_ack))
                    elif msg.w >= next_w:
                        pending[msg.w] = msg
            # simulate every window whose inputs are complete, in order
            while next_w in pending and _holds_frontier(rt, index, pending[next_w].frontier):
                g = pending.pop(next_w)
                try:
                    decided = rt.run(g.k0, g.k1, send, g.frontier)
                except SimulationDiverged as exc:
                    print(f"shoal vehicle {index}: stopped: {exc}", file=sys.stderr, flush=True)
                    status_pub.put(wire.encode_runtime(wire.Control("abort", str(exc))))
                    return EXIT_FAILED
                rows = np.ascontiguousarray(rt.rec.window_rows(g.k0, g.k1), dtype="<f8").tobytes()
                tmax = rt.rec.tmax
                tel_pub.put(
                    wire.encode_runtime(
                        wire.Telemetry(
                            index,
                            g.w,
                            g.k0,
                            g.k1,
                            n_fields,
                            rows,
                            (tmax[0], tmax[1], tmax[2]),
                            rt.state_vector(),
                            rejections(verifier, rt),
                        )
                    )
                )
                ev_pub.put(
                    wire.encode_runtime(
                        wire.Events(
                            index,
                            g.w,
                            tuple((e.src, e.seq, e.t_sent, e.step, e.outcome, e.delay) for e in decided),
                        )
                    )
                )
                st = rt.inbox.stats
                last_ack = wire.Ack(index, g.w, rt.sent, st.delivered, st.superseded, st.invalid)
                ack_pub.put(wire.encode_runtime(last_ack))
                next_w += 1
    except LostCoordinator:
        return EXIT_LOST_COORDINATOR
    except Aborted:
        return EXIT_ABORTED
    finally:
        token.undeclare()
        for sub in subs:
            sub.undeclare()
        tr.close()


def _holds_frontier(rt: VehicleRuntime, index: int, frontier: tuple[int, ...]) -> bool:
    got = rt.inbox.stats.received_from
    return all(got.get(j, 0) >= n for j, n in enumerate(frontier) if j != index)
