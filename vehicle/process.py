"""One AUV as an OS process on Zenoh: the thin shell around ``vehicle.runtime`` (DESIGN.md §3–§5).

The process connects as a client, declares its subscribers and publishers, then its liveliness
token (which means "ready"), and serves lockstep grants from the coordinator:

* a grant (w, k0, k1, frontier) is simulated once the inbox holds ``frontier[j]`` messages of
  every other sender j (DESIGN.md §5), so no result depends on Zenoh's timing;
* during the window every coordination message is published on ``auv/<i>/s`` as it is produced;
* at the end of the window the recorded rows go out on ``auv/<i>/telemetry`` and an ack on
  ``auv/<i>/ack``; a repeated grant is answered with the same ack.

It exits when the coordinator says stop or abort, when the coordinator's liveliness token goes
away or the router disappears (within about 2 s, ZENOH.md §11), and on SIGTERM/SIGINT. Zenoh
callbacks only enqueue; all work happens on the main thread (ZENOH.md §9).
"""

from __future__ import annotations

import queue
import signal
from typing import Any

import numpy as np
import zenoh

from channel import keys, wire
from channel.transport import ZenohTransport
from channel.zconfig import local_config, reliable_publisher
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
) -> int:
    """Run vehicle ``index`` of run ``run_id`` until stopped; returns the process exit status."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM → KeyboardInterrupt → close
    events: Events = queue.SimpleQueue()
    try:
        with zenoh.open(local_config("client", connect=connect, user=user, password=password)) as session:
            return _serve(session, rt, index, run_id, events)
    except KeyboardInterrupt:
        return EXIT_ABORTED


Events = queue.SimpleQueue[tuple[str, Any]]


def _serve(session: zenoh.Session, rt: VehicleRuntime, index: int, run_id: str, events: Events) -> int:
    tr = ZenohTransport(session)  # coordination messages go through the Transport interface
    s_key = keys.path_param(run_id, index)
    ack_pub = reliable_publisher(session, keys.ack(run_id, index))
    tel_pub = reliable_publisher(session, keys.telemetry(run_id, index), bulk=True)
    ev_pub = reliable_publisher(session, keys.events(run_id, index), bulk=True)
    status_pub = reliable_publisher(session, keys.status(run_id, index))
    coord_key = keys.alive(run_id, "coordinator")

    def on_runtime(smp: zenoh.Sample) -> None:
        events.put(("rt", smp.payload.to_bytes()))

    def on_alive(smp: zenoh.Sample) -> None:
        if str(smp.key_expr) == coord_key:
            events.put(("coord", smp.kind == zenoh.SampleKind.PUT))

    subs = [
        session.declare_subscriber(keys.clock(run_id), on_runtime),
        session.declare_subscriber(keys.control(run_id), on_runtime),
        session.liveliness().declare_subscriber(coord_key, on_alive, history=True),
    ]
    tr.subscribe(keys.all_path_params(run_id), lambda _key, payload, att: events.put(("s", (payload, att))))
    token = session.liveliness().declare_token(keys.alive(run_id, "auv", index))  # last: "ready"
    send = lambda m, pos: tr.publish(s_key, wire.encode(m), wire.encode_position(pos))  # noqa: E731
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
                rt.inbox.on_payload(*data)
            elif kind == "coord":
                if data:
                    coordinator_seen = True
                elif coordinator_seen:
                    raise LostCoordinator("coordinator token deleted")
            else:
                try:
                    msg = wire.decode_runtime(data)
                except wire.WireError:
                    continue  # counted by nobody: the recorder keeps it for the post-mortem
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
                    decided = rt.run(g.k0, g.k1, send)
                except SimulationDiverged as exc:
                    status_pub.put(wire.encode_runtime(wire.Control("abort", str(exc))))
                    return EXIT_FAILED
                i0, i1 = rt.rec.row_range(g.k0, g.k1)
                rows = np.ascontiguousarray(rt.rec.rows[i0:i1], dtype="<f8").tobytes()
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
