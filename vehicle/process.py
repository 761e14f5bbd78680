"""One AUV as an OS process on Zenoh: the thin shell around ``vehicle.service`` (docs/design.md §3–§5).

    python -m vehicle --connect ENDPOINT --run-id RUN_ID --setup FILE

The vehicle's resolved configuration (``vehicle.runtime.VehicleSetup``) comes from the coordinator,
pickled in ``FILE`` (``RUN_DIR/vehicles/<name>.setup``, written by ``shoal run`` before it starts
the vehicle; copy it to start a vehicle by hand on another host). It is trusted like the
coordinator itself: whoever can write it can run code as the vehicle. The Zenoh credentials and
the run's message key come from the environment (``SHOAL_ZENOH_USER``, ``SHOAL_ZENOH_PASSWORD``,
``SHOAL_RUN_KEY``), never from the command line (docs/zenoh.md §13).

The process connects as a client and hands every Zenoh callback to its main thread through a queue
(docs/zenoh.md §9), where the service handles it. From the moment its session is open it publishes
its sealed heartbeat (``channel.heartbeat``) from a thread of its own, and it watches the
coordinator's. It exits with the service's status (0 stop, 4 abort, 5 failed: a non-finite state,
or an exception in its handling of a message, whose traceback its log keeps), with 3 when the
coordinator's liveliness token goes or the router disappears (within about 2 s, docs/zenoh.md §11)
or when the coordinator's authentic heartbeat, once heard, has been missing for the deadline (2 s;
a twin of the coordinator's token cannot hide its death), with 4 on SIGTERM/SIGINT, and with 2 on
bad arguments.
"""

from __future__ import annotations

import argparse
import os
import pickle
import queue
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any, BinaryIO

from channel import auth, heartbeat, keys
from vehicle.runtime import VehicleSetup, warm_up
from vehicle.service import EXIT_ABORTED, EXIT_LOST_COORDINATOR, VehicleService

EXIT_USAGE = 2
POLL_S = 0.05  # how often the main loop looks at the router while waiting


def serve(
    setup: VehicleSetup,
    run_id: str,
    connect: Sequence[str],
    key: bytes,
    user: str | None = None,
    password: str | None = None,
) -> int:
    """Run the vehicle of ``setup`` in run ``run_id`` until it ends; returns the exit status."""
    import zenoh

    from channel.transport import ZenohTransport
    from channel.zconfig import local_config

    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM → KeyboardInterrupt → close
    work: queue.SimpleQueue[tuple[Callable[..., None], tuple[Any, ...]]] = queue.SimpleQueue()

    def deliver(handler: Callable[..., None]) -> Callable[..., None]:
        return lambda *args: work.put((handler, args))

    def report(why: str) -> None:
        if service.error is not None:  # where it raised, before the line the coordinator reads
            traceback.print_exception(service.error, file=sys.stderr)
        print(f"shoal vehicle {setup.index}: stopped: {why}", file=sys.stderr, flush=True)

    try:
        cfg = local_config("client", connect=list(connect), user=user, password=password)
        with zenoh.open(cfg) as session:
            bus = ZenohTransport(session)
            service = VehicleService.of(setup, run_id, bus, key, report)
            coordinator = heartbeat.Watch(key)
            coordinator.listen(bus, keys.heartbeat(run_id, "coordinator"))
            beat = heartbeat.Beat(bus, keys.heartbeat(run_id, "auv", setup.index), key)
            try:
                service.open(deliver)
                while service.exit is None:
                    try:
                        handler, args = work.get(timeout=POLL_S)
                    except queue.Empty:
                        if not bus.connected():
                            return EXIT_LOST_COORDINATOR
                    else:
                        handler(*args)
                    now = time.monotonic()
                    coordinator.awake(now)  # this process stalled: the heartbeats queued are not yet heard
                    if coordinator.silent(now):  # whatever its token says (a twin?)
                        report(coordinator.timing.silence("the coordinator"))
                        return EXIT_LOST_COORDINATOR
                return service.exit
            finally:
                service.close()
                beat.stop()
                bus.close()
    except KeyboardInterrupt:
        return EXIT_ABORTED


def read_setup(stream: BinaryIO, where: str) -> VehicleSetup:
    """The pickled ``VehicleSetup`` in ``stream``; ``ValueError`` naming ``where`` if it is not one."""
    try:
        setup = pickle.load(stream)
    except Exception as exc:  # anything unpickling can raise: the message says what and where
        raise ValueError(f"{where}: not a vehicle setup ({type(exc).__name__}: {exc})") from None
    if not isinstance(setup, VehicleSetup):
        raise ValueError(f"{where}: not a vehicle setup (a {type(setup).__name__})")
    return setup


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vehicle", description="One AUV of a shoal run.")
    ap.add_argument("--connect", required=True, action="append", metavar="ENDPOINT")
    ap.add_argument("--run-id", required=True)
    ap.add_argument(
        "--setup", required=True, metavar="FILE", help="the vehicle's setup, written by shoal run"
    )
    args = ap.parse_args(argv)
    try:
        key = auth.key_from_env()
        with open(args.setup, "rb") as f:
            setup = read_setup(f, args.setup)
    except (ValueError, OSError) as exc:
        print(f"shoal vehicle: {exc}", file=sys.stderr)
        return EXIT_USAGE
    warm_up((setup.member, setup.x0))  # the kernels from the disk cache before joining: window 0 at speed
    user, password = os.environ.get("SHOAL_ZENOH_USER"), os.environ.get("SHOAL_ZENOH_PASSWORD")
    return serve(setup, args.run_id, args.connect, key, user, password)
