"""Zenoh session configurations for shoal (docs/zenoh.md §1–§3, §6, §13).

Loopback only, multicast and gossip scouting off, no scouting delay, no shared memory (one path
for every payload, so an ack never overtakes its telemetry); the coordinator's session is the
router (on ``tcp/127.0.0.1:0``, port read back from the admin space) and every other process is a
client of it. Clients get a 10 s lease (``LEASE_MS``, Zenoh's default, written out): the router
drops a client whose link stays silent that long. A shorter lease made runs fail at start-up when
the machine stalled for a second or two (a vehicle's session dropped before its first window, and
the vehicle exited for having lost its router), and a session's lease cannot be changed once it is
open (zenoh-python 1.x ``Session`` has no config setter), so there is one lease for the whole run. A
dead process is still noticed at once (its socket closes), and a hung one by the sealed heartbeat's
2 s deadline (``channel.heartbeat``) once the run is under way. Everything that matters is published
reliably with blocking congestion control (docs/zenoh.md rule 2): only the channel model may lose
messages.
"""

from __future__ import annotations

import json
from typing import Any

import zenoh

LEASE_MS = 10_000  # ms: longer than any stall of a few seconds while the processes start


def local_config(
    mode: str = "client",
    listen: list[str] | tuple[str, ...] = (),
    connect: list[str] | tuple[str, ...] = (),
    adminspace: bool = False,
    lease_ms: int | None = LEASE_MS,
    user: str | None = None,
    password: str | None = None,
    dictionary_file: str | None = None,
) -> zenoh.Config:
    """A session config; ``user``/``password`` (router: plus ``dictionary_file``) enable usrpwd auth."""
    if mode not in ("router", "client", "peer"):
        raise ValueError(f"mode must be router, client or peer, got {mode!r}")
    for ep in listen:
        if not (ep.startswith("tcp/127.") or ep.startswith("unixsock-stream/")):
            raise ValueError(
                f"listen endpoint {ep!r}: shoal listens on loopback (tcp/127.x) or a unix socket only"
            )
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("scouting/delay", "0")
    c.insert_json5("transport/shared_memory/enabled", "false")  # docs/zenoh.md §1
    if adminspace:
        c.insert_json5("adminspace/enabled", "true")
    if lease_ms is not None:
        c.insert_json5("transport/link/tx/lease", str(lease_ms))
    if user is not None:
        auth: dict[str, Any] = {"user": user, "password": password or ""}
        if dictionary_file is not None:
            auth["dictionary_file"] = dictionary_file
        c.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    return c


def listen_locators(session: zenoh.Session) -> list[str]:
    """The locators this session listens on (needs ``adminspace`` enabled), e.g. ['tcp/127.0.0.1:39855']."""
    zid = str(session.zid())
    for reply in session.get(f"@/{zid}/*", timeout=2):
        if reply.ok is None:
            continue
        try:
            data = json.loads(reply.ok.payload.to_string())
        except (ValueError, UnicodeDecodeError):
            continue
        if isinstance(data, dict) and "locators" in data:
            return [str(x) for x in data["locators"]]
    return []


def reliable_publisher(session: zenoh.Session, key: str, bulk: bool = False) -> zenoh.Publisher:
    """A publisher that blocks rather than drops (docs/zenoh.md §4): REAL_TIME priority for clock,
    control and coordination; DATA for bulk telemetry and for what must not overtake it (a
    vehicle's ack follows its window's telemetry: one priority keeps them in order)."""
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.DATA if bulk else zenoh.Priority.REAL_TIME,
    )


def is_matched(pub: zenoh.Publisher) -> bool:
    """Whether at least one subscriber matches: ``matching_status.matching``, never ``bool(...)``
    (docs/zenoh.md §7; the type stub wrongly says ``bool``)."""
    return bool(pub.matching_status.matching)  # type: ignore[attr-defined]
