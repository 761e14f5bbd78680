"""The live view: a Foxglove WebSocket server on loopback, fed from the run's bus.

A real WebSocket client (``websockets``) speaks the Foxglove protocol to it: the server's channel
advertisements, a subscription, and the messages that follow.
"""

from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the live view needs the Foxglove SDK (shoal[viz])")
websockets = pytest.importorskip("websockets", reason="the test's WebSocket client")

from channel import auth, keys, wire  # noqa: E402
from channel.transport import MemoryTransport, Sealed  # noqa: E402
from coordinator.recording.live import LiveView  # noqa: E402
from coordinator.recording.view import pose  # noqa: E402
from vehicle.fields import FORMATION_FIELDS  # noqa: E402

pytestmark = pytest.mark.timeout(120)
PROTOCOL = "foxglove.sdk.v1"
NAMES = ("leader", "f1", "f2")


async def _advertised(ws: Any) -> dict[str, dict[str, Any]]:
    """The channels the server advertises, by topic (serverInfo comes first)."""
    channels: dict[str, dict[str, Any]] = {}
    while len(channels) < 5:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
        if msg["op"] == "advertise":
            channels.update({c["topic"]: c for c in msg["channels"]})
    return channels


async def _messages(ws: Any, n: int) -> list[tuple[int, Any]]:
    """(log time ns, JSON) of the next ``n`` binary message-data frames."""
    out = []
    while len(out) < n:
        data = await asyncio.wait_for(ws.recv(), 10)
        if isinstance(data, bytes) and data[0] == 1:
            out.append((int.from_bytes(data[5:13], "little"), json.loads(data[13:])))
    return out


async def _by_subscription(ws: Any, want: dict[int, int], timeout: float) -> dict[int, list[tuple[int, Any]]]:
    """(log time ns, JSON) of the binary message-data frames, by subscription id, until each
    subscription ``i`` has ``want[i]`` of them, within ``timeout`` s in all."""
    out: dict[int, list[tuple[int, Any]]] = {i: [] for i in want}
    deadline = time.monotonic() + timeout
    while any(len(out[i]) < n for i, n in want.items()):
        left = deadline - time.monotonic()
        assert left > 0, (
            f"not within {timeout:g} s: {want} messages, got { ({i: len(m) for i, m in out.items()}) }"
        )
        data = await asyncio.wait_for(ws.recv(), left)
        if isinstance(data, bytes) and data[0] == 1:
            sub = int.from_bytes(data[1:5], "little")
            out[sub].append((int.from_bytes(data[5:13], "little"), json.loads(data[13:])))
    return out


def test_the_live_view_advertises_its_channels_and_serves_authentic_telemetry() -> None:
    key, run = auth.new_key(), "livetest"
    bus = MemoryTransport()
    view = LiveView(run, key, NAMES, FORMATION_FIELDS, 1000)
    view.listen(bus)
    nf = len(FORMATION_FIELDS)
    rows = np.arange(3 * nf, dtype=np.float64).reshape(3, nf)
    rows[:, 0] = [0.5, 0.51, 0.52]  # t

    def telemetry(signer_key: bytes, w: int) -> None:
        tel = wire.Telemetry(1, w, 0, 1, nf, rows.tobytes(), (0.0, 0.0, 0.0))
        Sealed(bus, auth.Signer(signer_key)).put(keys.telemetry(run, 1), wire.encode_runtime(tel))

    async def client() -> list[tuple[int, Any]]:
        async with websockets.connect(f"ws://127.0.0.1:{view.port}", subprotocols=[PROTOCOL]) as ws:
            channels = await _advertised(ws)
            assert set(channels) == {
                "/leader/signals",
                "/f1/signals",
                "/f2/signals",
                "/tf",
                "/channel/events",
            }
            assert channels["/f1/signals"]["schemaName"] == "shoal.Signals"
            assert channels["/tf"]["schemaName"] == "foxglove.FrameTransform"
            assert json.loads(channels["/f1/signals"]["schema"])["properties"]["u"]["description"] == (
                "body velocity u [m/s]"
            )
            sub = {"id": 1, "channelId": channels["/f1/signals"]["id"]}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
            await asyncio.sleep(0.3)  # the subscription reaches the server
            telemetry(auth.new_key(), 0)  # a forgery: never shown
            telemetry(key, 0)
            bus.drain()
            return await _messages(ws, 3)

    try:
        got = asyncio.run(client())
    finally:
        view.close()
    assert [ns for ns, _ in got] == [500_000_000, 510_000_000, 520_000_000]
    for (_, msg), row in zip(got, rows.tolist(), strict=True):
        assert [msg[f] for f in FORMATION_FIELDS] == row
    assert view.shown == 3


def test_shoal_run_live_serves_a_running_distributed_run(tmp_path: Any) -> None:
    """A client of ``shoal run --live`` receives f2's rows and poses while the run goes: every
    value equals the run's saved trajectory at the same simulated time, bit for bit (the view
    writes each float as its shortest exact decimal, ``%r`` and ``json.dumps``)."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "--live", "--clock", "realtime",
           "--set", "run.duration=5", "-o", str(out)]  # fmt: skip
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    assert p.stderr is not None
    try:
        port = None
        for line in p.stderr:
            if m := re.search(r"live view on ws://127\.0\.0\.1:(\d+)", line):
                port = int(m.group(1))
                break
        assert port is not None

        async def client() -> dict[int, list[tuple[int, Any]]]:
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL]) as ws:
                channels = await _advertised(ws)
                subs = [{"id": 3, "channelId": channels["/f2/signals"]["id"]},
                        {"id": 4, "channelId": channels["/tf"]["id"]}]  # fmt: skip
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                # the first rows come once the vehicles have started and compiled their kernels,
                # which took over 10 s here with other test runs on the same 2 cores
                return await _by_subscription(ws, {3: 20, 4: 20}, 80.0)

        got = asyncio.run(client())
        p.communicate(timeout=60)  # read stderr to the end: a full pipe would stall the run
        assert p.returncode == 0
    finally:
        if p.poll() is None:
            p.kill()
    signals, tf = got[3], got[4]
    times = [msg["t"] for _, msg in signals]
    assert times == sorted(times) and times[0] >= 0.0 and times[-1] < 5.0
    assert all(ns == round(msg["t"] * 1e9) for ns, msg in signals)
    with np.load(out / "trajectories" / "B-tanh" / "f2.npz") as z:
        traj = {k: z[k] for k in z.files}
    row_at = {t: j for j, t in enumerate(traj["t"].tolist())}
    for _, msg in signals:
        assert set(msg) == set(FORMATION_FIELDS) <= set(traj)
        j = row_at[msg["t"]]  # a recorded time, exactly
        assert {f: traj[f][j].item() for f in FORMATION_FIELDS} == msg, msg["t"]
    poses = [(ns, msg) for ns, msg in tf if msg.get("child_frame_id") == "f2"]
    assert poses, [msg.get("child_frame_id") for _, msg in tf]
    ns_row = {round(t * 1e9): j for j, t in enumerate(traj["t"].tolist())}
    for ns, msg in poses:
        j = ns_row[ns]  # the last row of a window
        x, y, z, theta, psi = (traj[f][j].item() for f in ("x", "y", "z", "theta", "psi"))
        assert msg == pose("f2", ns, x, y, z, theta, psi), ns
