"""The live view of a run: ``shoal run … --live`` serves the channels of ``view.mcap`` over Foxglove's
WebSocket protocol on 127.0.0.1 while the run goes (needs the Foxglove SDK: ``pip install
'shoal[viz]'``).

It is one more listener on the run's bus (``channel.transport``), beside the recorder. It
checks the authentication tag of every telemetry and events block (``channel.auth``), so a
peer without the run key cannot draw into it. It decodes the blocks on a thread of its own,
because Zenoh's callback threads must only enqueue (docs/zenoh.md §9), and logs them on the
channels of ``coordinator.recording.view``, stamped with the simulated time:

* ``/<vehicle>/signals``: every recorded row, as JSON (the file's are Protobuf at the poses'
  rate, ``view``: a live view has no size to keep down, and its JSON is made a window at a time);
* ``/tf``: ``world`` → ``ned`` at every window of the leader (for clients that connect late), and
  every vehicle's pose at the end of each window;
* ``/channel/events``: every channel decision.

Under the lockstep clock the view runs as fast as the simulation; with ``--clock realtime`` it is
paced like the run. Connect Foxglove to ``ws://127.0.0.1:<port>`` (Open connection → Foxglove
WebSocket) and import ``docs/foxglove-layout.json``.
"""

from __future__ import annotations

import json
import math
import queue
import sys
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from channel import auth, keys, wire
from channel.transport import Declared, Transport
from coordinator.recording.view import SCHEMAS, event_log, pose, signal_template, signals_schema, world_to_ned
from vehicle.fields import FORMATION_FIELDS

POSE_FIELDS = ("t", "x", "y", "z", "theta", "psi")


def require_sdk() -> None:
    """Raise ``ImportError`` saying what to install when the Foxglove SDK is missing."""
    try:
        import foxglove  # noqa: F401  (only to say what is missing before anything runs)
    except ImportError:
        raise ImportError("--live needs the Foxglove SDK: pip install 'shoal[viz]'") from None


class LiveView:
    """A Foxglove WebSocket server on 127.0.0.1:``port`` (0: any free port, read back as ``port``)
    for the run ``run_id`` of ``names`` (leader first) recording ``fields`` at ``rate`` steps/s."""

    def __init__(
        self,
        run_id: str,
        key: bytes | None,
        names: Sequence[str],
        fields: Sequence[str],
        rate: int,
        port: int = 0,
    ):
        import foxglove

        self.run_id, self.names, self.fields, self.rate = run_id, list(names), list(fields), rate
        self._verifier = auth.Verifier(key)
        self._ctx = foxglove.Context()
        self._server = foxglove.start_server(name="shoal", host="127.0.0.1", port=port, context=self._ctx)
        self.port: int = self._server.port

        def channel(topic: str, name: str, schema: dict[str, Any]) -> Any:
            s = foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())
            return foxglove.Channel(topic, schema=s, message_encoding="json", context=self._ctx)

        self._signals = [
            channel(f"/{n}/signals", "shoal.Signals", signals_schema(fields)) for n in self.names
        ]
        self._tf = channel("/tf", "foxglove.FrameTransform", SCHEMAS["foxglove.FrameTransform"])
        self._events = channel("/channel/events", "foxglove.Log", SCHEMAS["foxglove.Log"])
        self._template = signal_template(self.fields)
        self._pose_cols = [self.fields.index(f) for f in POSE_FIELDS]
        self._work: queue.SimpleQueue[tuple[str, bytes, bytes | None] | None] = queue.SimpleQueue()
        self._declared: list[Declared] = []
        self._thread = threading.Thread(target=self._serve, name="shoal-live-view", daemon=True)
        self._thread.start()
        self.shown = 0  # rows logged on the signals channels

    def listen(self, bus: Transport) -> None:
        """Subscribe to every vehicle's telemetry and channel events on ``bus`` (callbacks only enqueue)."""
        root = keys.root(self.run_id)
        put = self._work.put
        self._declared = [
            bus.subscribe(f"{root}/auv/*/telemetry", lambda k, p, a: put((k, p, a))),
            bus.subscribe(f"{root}/auv/*/events", lambda k, p, a: put((k, p, a))),
        ]

    def close(self) -> None:
        """Stop listening, log what is queued, stop the server."""
        for d in self._declared:
            d.undeclare()
        self._work.put(None)
        self._thread.join(timeout=10)
        self._server.stop()

    def _serve(self) -> None:
        self._tf.log(json.dumps(world_to_ned()).encode(), log_time=0)
        while (item := self._work.get()) is not None:
            key, payload, attachment = item
            try:
                self._verifier.open(key, payload, attachment, wire.MAX_RUNTIME_BYTES)
                msg = wire.decode_runtime(payload)
            except (auth.Rejected, wire.WireError):
                continue
            if isinstance(msg, wire.Telemetry) and 0 <= msg.src < len(self.names):
                self._telemetry(msg)
            elif isinstance(msg, wire.Events) and 0 <= msg.dst < len(self.names):
                dst = self.names[msg.dst]
                for src, seq, t_sent, step, outcome, delay in msg.rows:
                    ns, log = event_log(step, dst, src, seq, t_sent, outcome, delay, self.names, self.rate)
                    self._events.log(json.dumps(log).encode(), log_time=ns)

    def _telemetry(self, msg: wire.Telemetry) -> None:
        if msg.n_fields != len(self.fields) or not msg.rows:
            return
        rows = np.frombuffer(msg.rows, dtype="<f8").reshape(-1, msg.n_fields)
        channel = self._signals[msg.src]
        for row in rows.tolist():
            if all(map(math.isfinite, row)):
                channel.log((self._template % tuple(row)).encode(), log_time=max(0, round(row[0] * 1e9)))
                self.shown += 1
        t, x, y, z, theta, psi = (float(rows[-1, j]) for j in self._pose_cols)
        ns = max(0, round(t * 1e9))
        if msg.src == 0:  # for the clients that came late
            self._tf.log(json.dumps(world_to_ned()).encode(), log_time=ns)
        self._tf.log(json.dumps(pose(self.names[msg.src], ns, x, y, z, theta, psi)).encode(), log_time=ns)


def open_live(
    port: int, run_id: str, key: bytes | None, names: Sequence[str], rate: int, bus: Transport
) -> LiveView:
    """The live view of run ``run_id`` on ``bus``, listening; it says where on stderr."""
    view = LiveView(run_id, key, names, FORMATION_FIELDS, rate, port)
    view.listen(bus)
    print(f"shoal: live view on ws://127.0.0.1:{view.port} (Foxglove: Open connection → Foxglove WebSocket)",
          file=sys.stderr, flush=True)  # fmt: skip
    return view
