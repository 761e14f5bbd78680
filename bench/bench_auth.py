"""Benchmark: the cost of message authentication, ``channel.auth`` (not a test).

    .venv/bin/python bench/bench_auth.py

Times ``Signer.seal`` and ``Verifier.open`` for a coordination message (the 51-byte s with its
24-byte position) and for a telemetry block of one 0.1 s window (10 rows of 39 float64, plus the
msgpack framing: about 3 kB) and of a 1 s window (about 31 kB); and, side by side, the bare MAC
that ``channel.auth`` uses (keyed BLAKE2b, 128 bits) against HMAC-SHA256 truncated to 128 bits,
which it used before.
"""

from __future__ import annotations

import hashlib
import hmac
import timeit

from channel import auth

CASES = {
    "s message (51 B)": 51,
    "telemetry, 0.1 s window (3.2 kB)": 3_200,
    "telemetry, 1 s window (31 kB)": 31_300,
}


def time_one(key: bytes, size: int) -> tuple[float, float]:
    """Seconds per ``seal`` and per ``open`` of a ``size``-byte payload with a 24-byte position."""
    payload, topic, extra = b"x" * size, "shoal/abcdef012345/auv/1/telemetry", b"p" * 24
    n = 20_000 if size < 10_000 else 2_000
    signer = auth.Signer(key)
    seal = timeit.timeit(lambda: signer.seal(topic, payload, extra), number=n) / n
    fresh = auth.Signer(key)
    atts = iter([fresh.seal(topic, payload, extra) for _ in range(n)])  # counters 1..n: all fresh
    verifier = auth.Verifier(key)
    opened = timeit.timeit(lambda: verifier.open(topic, payload, next(atts), size), number=n) / n
    return seal, opened


def time_macs(key: bytes, size: int) -> tuple[float, float]:
    """Seconds per tag of a ``size``-byte message: keyed BLAKE2b-128, HMAC-SHA256/128."""
    msg = b"x" * (size + 60)  # the payload and the length-prefixed topic, counter and position
    n = 20_000 if size < 10_000 else 2_000
    blake = timeit.timeit(lambda: hashlib.blake2b(msg, key=key, digest_size=16).digest(), number=n) / n
    sha = timeit.timeit(lambda: hmac.digest(key, msg, hashlib.sha256)[:16], number=n) / n
    return blake, sha


def main() -> None:
    key = auth.new_key()
    print("| message | seal (µs) | open (µs) | keyed BLAKE2b (µs) | HMAC-SHA256 (µs) | ratio |")
    print("|---|---|---|---|---|---|")
    for name, size in CASES.items():
        seal, opened = time_one(key, size)
        blake, sha = time_macs(key, size)
        print(
            f"| {name} | {seal * 1e6:.1f} | {opened * 1e6:.1f} | {blake * 1e6:.2f} | {sha * 1e6:.2f} "
            f"| {sha / blake:.2f} |"
        )


if __name__ == "__main__":
    main()
