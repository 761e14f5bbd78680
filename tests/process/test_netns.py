"""Every process of a run on a host of its own: network namespaces, a bridge and nftables faults.

The topology (docs/multihost.md §3): a namespace ``<tag>-router`` holds a Linux bridge
(10.77.0.1/24) and an external Zenoh router listening on ``tcp/10.77.0.1:7447`` with a usrpwd
dictionary; the coordinator (``shoal run --connect … --launch 'ip netns exec <tag>-{name}'``) and
each of its children (the recorder and every vehicle) live in a namespace of their own, joined to
the bridge by a veth pair, so every message crosses a real TCP link between network stacks.
Nothing is added to the root namespace; deleting the namespaces (the fixture's finalizer, also on
failure) removes every veth, address and nftables rule with them.

Checked: the run equals the in-process run bit for bit; so it does with a share of one vehicle's
packets dropped in both directions (TCP retransmits them); and a link cut for about a second
either leaves the run bit-identical or ends in that vehicle reported lost, as a death is, with the
others untouched. Each vehicle's namespace counts its packets, which shows its traffic really went
over its own link (and that the faults hit it).
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from polling import running_record, until

from coordinator.engines.inprocess import run_formation
from coordinator.scenario.spec import load

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
VEHICLES = ("leader", "f1", "f2")  # case2
HOSTS = ("coord", "recorder", *VEHICLES)  # one namespace each, besides the router's
SUBNET = "10.77.0"
PORT = 7447
LOCATOR = f"tcp/{SUBNET}.1:{PORT}"
OVERRIDES = ["run.duration=3"]
DROP_PERCENT = 10  # of the packets of f2's link, both ways
CUT_S = 1.0
WAIT_S = 60.0

ROUTER = """
import json, sys
import zenoh
from channel.zconfig import local_config
locator, dictionary, password = sys.argv[1], sys.argv[2], sys.stdin.readline().strip()
c = local_config("router", adminspace=True, lease_ms=None, user="router", password=password,
                 dictionary_file=dictionary)
c.insert_json5("listen/endpoints", json.dumps([locator]))  # shoal itself listens on loopback only
with zenoh.open(c):
    print("listening", flush=True)
    sys.stdin.read()  # until the test closes our stdin
"""


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


def _nft(ns: str, *commands: str) -> str:
    """Run nft commands (one per call of ``nft``) in namespace ``ns``; the last one's output."""
    out = ""
    for cmd in commands:
        out = subprocess.run(
            ["ip", "netns", "exec", ns, "nft", *cmd.split()],
            check=True, capture_output=True, text=True, timeout=10,
        ).stdout  # fmt: skip
    return out


class Net:
    """The namespaces of one test module, the router in one of them, and the faults of a link."""

    def __init__(self, tag: str) -> None:
        self.tag = tag
        self.made: list[str] = []
        self.router: subprocess.Popen[str] | None = None
        self.secrets = Path(tempfile.mkdtemp(prefix="shoal-netns-"))
        self.user, self.password = "shoal-test", secrets.token_urlsafe(16)

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def add_ns(self, host: str) -> str:
        ns = self.ns(host)
        _ip("netns", "add", ns)
        self.made.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")
        return ns

    def build(self) -> None:
        """The router's namespace with its bridge, then every host's, wired to the bridge."""
        router = self.add_ns("router")
        _ip("-n", router, "link", "add", "br0", "type", "bridge")
        _ip("-n", router, "addr", "add", f"{SUBNET}.1/24", "dev", "br0")
        _ip("-n", router, "link", "set", "br0", "up")
        for i, host in enumerate(HOSTS, start=2):
            ns, port = self.add_ns(host), f"v-{host}"
            _ip("-n", router, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns)
            _ip("-n", router, "link", "set", port, "master", "br0", "up")
            _ip("-n", ns, "addr", "add", f"{SUBNET}.{i}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            self.add_counters(ns)

    @staticmethod
    def add_counters(ns: str) -> None:
        """Count every packet in and out of ``ns``; both directions pass the (empty) chain ``fault``."""
        _nft(ns, "add table inet shoal", "add chain inet shoal fault")
        for chain, hook in (("rx", "input"), ("tx", "output")):
            _nft(ns, f"add chain inet shoal {chain} {{ type filter hook {hook} priority 0 ; }}",
                 f"add rule inet shoal {chain} oifname != lo iifname != lo counter jump fault")  # fmt: skip

    def start_router(self) -> None:
        """The external router in its namespace, admitting only ``self.user``; returns once it listens."""
        dictionary = self.secrets / "credentials"
        with os.fdopen(os.open(dictionary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "w") as f:
            f.write(f"{self.user}:{self.password}\n")
        self.router = subprocess.Popen(
            ["ip", "netns", "exec", self.ns("router"), sys.executable, "-c", ROUTER, LOCATOR,
             str(dictionary)], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert self.router.stdin is not None and self.router.stdout is not None
        self.router.stdin.write(secrets.token_urlsafe(16) + "\n")  # its own password, not on argv
        self.router.stdin.flush()
        assert self.router.stdout.readline().strip() == "listening", "the router did not start"

    def fault(self, host: str, rule: str | None) -> None:
        """Put ``rule`` (an nft statement) on ``host``'s link, both ways, or (None) clear it."""
        _nft(self.ns(host), "flush chain inet shoal fault")
        if rule is not None:
            _nft(self.ns(host), f"add rule inet shoal fault {rule}")

    def counters(self, host: str) -> dict[str, int]:
        """Packets counted on ``host``'s link: ``rx``, ``tx`` (every one) and ``fault`` (those a
        fault rule matched)."""
        data = json.loads(_nft(self.ns(host), "-j list table inet shoal"))
        out = {"rx": 0, "tx": 0, "fault": 0}
        for item in data["nftables"]:
            rule = item.get("rule")
            if rule is not None:
                out[rule["chain"]] += sum(e["counter"]["packets"] for e in rule["expr"] if "counter" in e)
        return out

    def close(self) -> None:
        if self.router is not None:
            if self.router.stdin is not None:
                self.router.stdin.close()
            try:
                self.router.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.router.kill()
                self.router.wait()
        for ns in reversed(self.made):  # takes its veths, addresses and nftables rules with it
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        shutil.rmtree(self.secrets, ignore_errors=True)


REQUIRE_ENV = "SHOAL_REQUIRE_NETNS"  # 1: a machine that cannot run this test fails it instead of skipping


def _unavailable() -> str | None:
    """Why this machine cannot run the test, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"{tool!r} is not installed (iproute2, nftables)"
    probe = f"shoal-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True, timeout=10)
    if made.returncode != 0:
        return f"cannot create a network namespace: {made.stderr.strip()}"
    nft = subprocess.run(["ip", "netns", "exec", probe, "nft", "list", "ruleset"],
                         capture_output=True, text=True, timeout=10)  # fmt: skip
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=10)
    return None if nft.returncode == 0 else f"nft does not work in a namespace: {nft.stderr.strip()}"


@pytest.fixture(scope="module")
def net() -> Iterator[Net]:
    why = _unavailable()
    if why is not None and os.environ.get(REQUIRE_ENV) == "1":
        pytest.fail(f"{REQUIRE_ENV}=1 and the namespace test cannot run: {why}")
    if why is not None:
        pytest.skip(why)
    n = Net(f"shoal{os.getpid()}")
    try:
        n.build()
        n.start_router()
        yield n
    finally:
        n.close()
    assert not any(ns.startswith(n.tag + "-") for ns in os.listdir("/run/netns")), "a namespace is left"


@pytest.fixture(scope="module")
def reference() -> dict[str, dict[str, np.ndarray]]:
    sc = load(ROOT / "scenarios" / "case2.toml", OVERRIDES)
    return {n: r.traj for n, r in run_formation(sc, "fosmo").vehicles.items()}


class Run:
    """``shoal run case2`` in the coordinator's namespace, its children each in their own."""

    def __init__(self, net: Net, out: Path) -> None:
        self.out, self.err = out, out.with_suffix(".err")
        launch = f"ip netns exec {net.ns('{name}')}"
        cmd = ["ip", "netns", "exec", net.ns("coord"), sys.executable, "-m", "coordinator.cli", "run",
               "case2", "--connect", LOCATOR, "--launch", launch, "-o", str(out)]  # fmt: skip
        for o in OVERRIDES:
            cmd += ["--set", o]
        env = {**os.environ, "SHOAL_ZENOH_USER": net.user, "SHOAL_ZENOH_PASSWORD": net.password}
        with self.err.open("wb") as f:
            self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=f, env=env)

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")

    def running(self) -> None:
        """Return once every process is up (run.json says "running" then, before the first window)."""
        until(
            lambda: running_record(self.out / "run.json"),
            WAIT_S,
            lambda: f"the run did not start (run.json never said running):\n{self.stderr()}",
            check=self._check_alive,
        )

    def _check_alive(self) -> None:
        assert self.proc.poll() is None, f"shoal run exited before the run started:\n{self.stderr()}"

    def wait(self) -> int:
        try:
            return self.proc.wait(timeout=WAIT_S)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()

    def timing(self) -> str:
        """The start-up and lockstep times of run.json, for the record (docs/multihost.md §3)."""
        r = json.loads((self.out / "run.json").read_text())
        return f"start-up {r.get('startup_to_first_window_s')} s, lockstep {r.get('wall_s')} s"

    def metrics(self) -> dict[str, Any]:
        m: dict[str, Any] = json.loads((self.out / "metrics.json").read_text())["variants"]["B-tanh"]
        return m

    def same_as(self, ref: dict[str, dict[str, np.ndarray]], names: tuple[str, ...] = VEHICLES) -> bool:
        """Whether the trajectories of ``names`` equal ``ref``'s bit for bit."""
        for name in names:
            with np.load(self.out / "trajectories" / "B-tanh" / f"{name}.npz") as z:
                if set(z.files) != set(ref[name]) or any(
                    z[k].tobytes() != ref[name][k].tobytes() for k in ref[name]
                ):
                    return False
        return True


@pytest.fixture
def link(net: Net) -> Iterator[Net]:
    """``net`` with no fault on any link before and after the test."""
    for host in VEHICLES:
        net.fault(host, None)
    yield net
    for host in VEHICLES:
        net.fault(host, None)


@pytest.mark.timeout(90)
def test_each_process_in_its_own_namespace_gives_the_inprocess_trajectories(
    link: Net, reference: dict[str, dict[str, np.ndarray]], tmp_path: Path
) -> None:
    before = {h: link.counters(h) for h in ("recorder", *VEHICLES)}
    t0 = time.monotonic()
    run = Run(link, tmp_path / "clean")
    assert run.wait() == 0, run.stderr()
    print(f"the run took {time.monotonic() - t0:.1f} s ({run.timing()})")
    run_json = json.loads((run.out / "run.json").read_text())
    assert run_json["router"] == LOCATOR and run_json["status"] == "ok"
    assert run.same_as(reference)
    for host, b in before.items():  # every child's traffic went over its own link
        c = link.counters(host)
        assert c["rx"] - b["rx"] > 100 and c["tx"] - b["tx"] > 100, (host, b, c)


@pytest.mark.timeout(120)
def test_dropped_packets_on_a_vehicle_link_change_nothing(
    link: Net, reference: dict[str, dict[str, np.ndarray]], tmp_path: Path
) -> None:
    """TCP retransmits what nftables drops: the run is slower, not different."""
    link.fault("f2", f"numgen random mod 100 < {DROP_PERCENT} counter drop")
    before, t0 = link.counters("f2"), time.monotonic()
    run = Run(link, tmp_path / "lossy")
    assert run.wait() == 0, run.stderr()
    wall = time.monotonic() - t0
    c = link.counters("f2")
    sent = c["rx"] - before["rx"] + c["tx"] - before["tx"]
    print(f"f2: {c['fault']} of {sent} packets dropped; the run took {wall:.1f} s ({run.timing()})")
    assert 10 < c["fault"] < 0.2 * sent, (c, sent)
    assert run.same_as(reference) and run.metrics()["errors"] == []


@pytest.mark.timeout(120)
def test_a_vehicle_link_cut_for_a_second_is_recovered_or_the_vehicle_lost(
    link: Net, reference: dict[str, dict[str, np.ndarray]], tmp_path: Path
) -> None:
    """A cut of a second: either TCP, the lease and the heartbeat ride it out (bit-identical) or
    the vehicle is lost exactly as a dead one is, and the others finish as they would have."""
    run = Run(link, tmp_path / "cut")
    run.running()
    link.fault("f2", "counter drop")
    t_cut, wall_cut = time.monotonic(), time.time()
    while link.counters("f2")["fault"] == 0:  # the cut has bitten: f2 tried to talk
        assert time.monotonic() - t_cut < WAIT_S and run.proc.poll() is None, run.stderr()
        time.sleep(0.01)
    time.sleep(max(0.0, CUT_S - (time.monotonic() - t_cut)))  # the cut's length: a time, not a condition
    link.fault("f2", None)
    rc = run.wait()
    m = run.metrics()
    lost = m["vehicle_loss"]["lost"] if m.get("vehicle_loss") else []
    print(f"status {rc}, {time.monotonic() - t_cut:.1f} s after the cut; lost {lost}; "
          f"detected {[round(x['detected_at'] - wall_cut, 2) for x in lost]} s after the cut")  # fmt: skip
    if rc == 0:
        assert run.same_as(reference) and m["errors"] == []
        return
    assert rc == 1, run.stderr()
    (loss,) = m["vehicle_loss"]["lost"]
    assert loss["vehicle"] == "f2" and any("f2 lost" in e for e in m["errors"]), m
    assert run.same_as(reference, ("leader", "f1"))  # the followers use only the leader's s
