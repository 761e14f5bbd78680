"""Benchmark: numba against Cython (pure-Python mode) on a subset of the vehicle step (not a test).

    .venv/bin/pip install cython   # once; the script exits with status 2 without it
    .venv/bin/python bench/bench_compilers.py [--steps 200000] [--cflags "-O2 -ffp-contract=off"]

The subset, per control step at dt = 1 ms, from a state whose velocities start at 0:

* ``soe_advance`` on 5 channels (the velocities u, v, w, q, r, so x_0 = 0) with the kernel of
  ``SOEKernel.build(-0.5, 1e-3, 300.0)`` (P = 70 modes);
* G(x) by ``lumped``, then one RK4 step of the 10-state model with constant τ and a constant
  disturbance τ_d (a 5-vector, N and N·m): 4 × ``lumped`` + ``deriv`` in all.

Engines, each looping over ``--steps`` steps inside compiled code:

* numba, project path: the project's ``rk4_step``/``lumped``/``soe_advance`` in a driver loop
  compiled by ``vehicle.compiled.kernel``; τ_d is a ``Disturbance`` of constants whose programs
  are evaluated (2 ``disturbance_at`` per step, as in the vehicle step: more work than the other
  two rows, same numbers);
* numba, same arithmetic: the project's ``lumped``/``rk4_step``/``soe_advance`` with τ_d passed as
  a constant tuple;
* Cython: the same arithmetic in a pure-Python-mode module (``cython.double``, ``@cython.cfunc``,
  ctuples, typed memoryviews, no bounds/wraparound checks, C division as numba's
  ``error_model="numpy"``), written to a temporary directory and built with cythonize + setuptools
  and ``--cflags`` (default ``-O2 -ffp-contract=off``: no fast-math and no FMA, as numba here;
  they come after Python's own CFLAGS, so their ``-O`` wins).

Printed: a Markdown table with the µs per step (thread CPU time of the loop, best of ``--repeat``
runs, so that other load on the machine counts little; wall time in brackets); the start-up of
a fresh ``python -c`` that imports the engine and makes its first call (1 step), wall time in s,
best of ``--startup-repeat``, with numba's on-disk cache warm (filled by the throughput run); the
cold start-up with an empty numba cache (best of ``--cold-repeat``; for Cython the build time
instead, paid once ahead of time); Rss and Private_Dirty (MiB) of that process after its first
call, from its smaps_rollup; and whether the final state, outputs and SOE memory of the loop
equal the first row's bit for bit (else the largest relative difference). Baseline rows give the
same start-up and memory figures for processes that only import numpy, numpy + numba, or the
project's modules interpreted (``SHOAL_JIT=0``: numpy, scipy, no numba). A second table splits
each start-up into wall and CPU (user + sys) time of the process, and the import of the engine
module and the first call as timed inside it (s). The header gives the load average: figures
taken on a busy machine are slower and noisier, the wall times more than the CPU times.

Every child process gets its own numba cache in a temporary directory (``SHOAL_CACHE_DIR``), so
the user's kernel cache is neither used nor touched; all temporary directories are removed.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

from vehicle.compiled import kernel
from vehicle.fractional import FloatArray, PackedKernel, SOEKernel, soe_advance
from vehicle.model import (
    Disturbance,
    DisturbancePhase,
    PackedParams,
    Program,
    State,
    Vec3,
    Vec5,
    VehicleParams,
    disturbance_at,
    lumped,
    rk4_step,
)

ROOT = Path(__file__).resolve().parents[1]
BENCH = Path(__file__).resolve().parent

DT = 1e-3  # s
CHANNELS = 5
X0 = (0.0, 0.0, 5.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0)  # at rest, 5 m deep, heading 0.3 rad
TAU = (60.0, 4.0, 3.0)  # N, N·m, N·m
TAU_D = (5.0, -3.0, 2.0, 1.5, -1.0)  # N, N, N, N·m, N·m
CURRENT = (0.1, -0.05, 0.0)  # m/s in I


# --- numba side: the project's kernels in a driver loop -------------------------------------


@kernel
def _loop_project(
    x: State, tau: Vec3, dt: float, p: PackedParams, current: Vec3, dist: Program,
    Z: FloatArray, k: PackedKernel, xs: FloatArray, dm: FloatArray, dm1: FloatArray, steps: int,
) -> State:  # fmt: skip
    """``steps`` steps as the vehicle step does them: τ_d from the disturbance programs at t_k + dt/2
    and t_k + dt (the end value carried into the next step), the project's ``rk4_step``."""
    rate = 1.0 / dt
    d = disturbance_at(dist, 0.0)
    for n in range(steps):
        xs[0], xs[1], xs[2], xs[3], xs[4] = x[5], x[6], x[7], x[8], x[9]
        soe_advance(Z, n, xs, k, dm, dm1)
        g0 = lumped(x, d, p)
        d_mid = disturbance_at(dist, (2 * n + 1) / (2 * rate))
        d_end = disturbance_at(dist, (n + 1) / rate)
        x = rk4_step(x, tau, dt, p, current, g0, d_mid, d_end)
        d = d_end
    return x


@kernel
def _loop_same(
    x: State, tau: Vec3, dt: float, p: PackedParams, current: Vec3, d: Vec5,
    Z: FloatArray, k: PackedKernel, xs: FloatArray, dm: FloatArray, dm1: FloatArray, steps: int,
) -> State:  # fmt: skip
    """``steps`` steps with the project's ``lumped`` and ``rk4_step`` and a constant τ_d."""
    for n in range(steps):
        xs[0], xs[1], xs[2], xs[3], xs[4] = x[5], x[6], x[7], x[8], x[9]
        soe_advance(Z, n, xs, k, dm, dm1)
        g0 = lumped(x, d, p)
        x = rk4_step(x, tau, dt, p, current, g0, d, d)
    return x


def _f(a: FloatArray) -> tuple[float, ...]:
    return tuple(float(v) for v in a)


def run_project(
    x0: FloatArray, tau: FloatArray, m: FloatArray, d: FloatArray, w_bg: float, current: FloatArray,
    tau_d: FloatArray, dt: float, Z: FloatArray, E: FloatArray, c1: FloatArray, c2: FloatArray,
    wf: FloatArray, scal: FloatArray, xs: FloatArray, dm: FloatArray, dm1: FloatArray, steps: int,
) -> State:  # fmt: skip
    """The numba project path, called as the Cython ``run`` (``Z``, ``dm``, ``dm1`` are written)."""
    phase = DisturbancePhase(0.0, *(repr(v) for v in _f(tau_d)))  # repr round-trips exactly
    p: PackedParams = (_f(m), _f(d), float(w_bg))  # type: ignore[assignment]
    k: PackedKernel = (E, c1, c2, wf, *_f(scal))  # type: ignore[assignment]
    dist = Disturbance([phase]).program
    return _loop_project(_f(x0), _f(tau), dt, p, _f(current), dist, Z, k, xs, dm, dm1, steps)  # type: ignore[arg-type]


def run_same(
    x0: FloatArray, tau: FloatArray, m: FloatArray, d: FloatArray, w_bg: float, current: FloatArray,
    tau_d: FloatArray, dt: float, Z: FloatArray, E: FloatArray, c1: FloatArray, c2: FloatArray,
    wf: FloatArray, scal: FloatArray, xs: FloatArray, dm: FloatArray, dm1: FloatArray, steps: int,
) -> State:  # fmt: skip
    """The numba same-arithmetic driver, called as the Cython ``run``."""
    p: PackedParams = (_f(m), _f(d), float(w_bg))  # type: ignore[assignment]
    k: PackedKernel = (E, c1, c2, wf, *_f(scal))  # type: ignore[assignment]
    return _loop_same(_f(x0), _f(tau), dt, p, _f(current), _f(tau_d), Z, k, xs, dm, dm1, steps)  # type: ignore[arg-type]


# --- Cython side: the same arithmetic in pure-Python mode -----------------------------------

_CYTHON_SOURCE = '''\
"""The benchmark subset (RK4 of the 10-state model, soe_advance) in Cython pure-Python mode."""

import cython
from cython.cimports.libc.math import NAN, cos, expm1, log1p, pow, sin

COMPILED = cython.compiled


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
@cython.cdivision(True)
def lumped(x: _S10_, d: _V5_, m: _V5_, dd: _V5_, w_bg: cython.double) -> _V5_:
    th: cython.double = x[3]
    u: cython.double = x[5]
    v: cython.double = x[6]
    w: cython.double = x[7]
    q: cython.double = x[8]
    r: cython.double = x[9]
    return (
        (m[1] * v * r - m[2] * w * q - dd[0] * u + d[0]) / m[0],
        (-m[0] * u * r - dd[1] * v + d[1]) / m[1],
        (m[0] * u * q - dd[2] * w + d[2]) / m[2],
        ((m[2] - m[0]) * u * w - dd[3] * q - w_bg * sin(th) + d[3]) / m[3],
        ((m[0] - m[1]) * u * v - dd[4] * r + d[4]) / m[4],
    )


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
@cython.cdivision(True)
def deriv(x: _S10_, g: _V5_, tau: _V3_, m: _V5_, cur: _V3_) -> _S10_:
    th: cython.double = x[3]
    ps: cython.double = x[4]
    u: cython.double = x[5]
    v: cython.double = x[6]
    w: cython.double = x[7]
    ct: cython.double = cos(th)
    st: cython.double = sin(th)
    cp: cython.double = cos(ps)
    sp: cython.double = sin(ps)
    a: cython.double = u * ct + w * st
    return (
        a * cp - v * sp + cur[0],
        a * sp + v * cp + cur[1],
        -u * st + w * ct + cur[2],
        x[8],
        x[9] / ct,
        g[0] + tau[0] / m[0],
        g[1],
        g[2],
        g[3] + tau[1] / m[3],
        g[4] + tau[2] / m[4],
    )


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def axpy(x: _S10_, h: cython.double, k: _S10_) -> _S10_:
    return (
        x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3], x[4] + h * k[4],
        x[5] + h * k[5], x[6] + h * k[6], x[7] + h * k[7], x[8] + h * k[8], x[9] + h * k[9],
    )


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
@cython.cdivision(True)
def rk4(
    x: _S10_, tau: _V3_, dt: cython.double, m: _V5_, dd: _V5_, w_bg: cython.double, cur: _V3_,
    d: _V5_, g0: _V5_,
) -> _S10_:
    h2: cython.double = 0.5 * dt
    k1: _S10_ = deriv(x, g0, tau, m, cur)
    x2: _S10_ = axpy(x, h2, k1)
    k2: _S10_ = deriv(x2, lumped(x2, d, m, dd, w_bg), tau, m, cur)
    x3: _S10_ = axpy(x, h2, k2)
    k3: _S10_ = deriv(x3, lumped(x3, d, m, dd, w_bg), tau, m, cur)
    x4: _S10_ = axpy(x, dt, k3)
    k4: _S10_ = deriv(x4, lumped(x4, d, m, dd, w_bg), tau, m, cur)
    h6: cython.double = dt / 6.0
    return (
        x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        x[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        x[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        x[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
        x[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
        x[7] + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        x[8] + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
        x[9] + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
    )


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
@cython.cdivision(True)
def singular_coef(
    n: cython.Py_ssize_t, nu: cython.double, tau_coef: cython.double, sigma_coef: cython.double,
    dt: cython.double,
) -> cython.double:
    d_n: cython.double = 1.0
    d_m: cython.double = 1.0
    if n != 1:
        d_n = -pow(cython.cast(cython.double, n), nu) * expm1(nu * log1p(-1.0 / n))
    m: cython.Py_ssize_t = n - 1
    if m != 1:
        d_m = -pow(cython.cast(cython.double, m), nu) * expm1(nu * log1p(-1.0 / m))
    bdf2_tau: cython.double = tau_coef * (3.0 * d_n - d_m) / (2.0 * dt)
    return sigma_coef * pow(cython.cast(cython.double, n), nu - 1.0) - bdf2_tau


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
@cython.boundscheck(False)
@cython.wraparound(False)
@cython.initializedcheck(False)
@cython.cdivision(True)
def soe_advance(
    Z: cython.double[:, ::1], n: cython.Py_ssize_t, x: cython.double[::1],
    E: cython.double[::1], c1: cython.double[::1], c2: cython.double[::1], wf: cython.double[::1],
    local_prev: cython.double, local_new: cython.double, dt: cython.double, nu: cython.double,
    tau_coef: cython.double, sigma_coef: cython.double,
    dm: cython.double[::1], dm1: cython.double[::1],
) -> cython.void:
    P: cython.Py_ssize_t = E.shape[0]
    xa_: cython.Py_ssize_t = P
    xb_: cython.Py_ssize_t = P + 1
    ia_: cython.Py_ssize_t = P + 2
    ib_: cython.Py_ssize_t = P + 3
    d_: cython.Py_ssize_t = P + 4
    x0_: cython.Py_ssize_t = P + 5
    kappa: cython.double = 0.0
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    xn: cython.double
    x0: cython.double
    d: cython.double
    h: cython.double
    acc: cython.double
    for i in range(Z.shape[0]):
        xn = x[i]
        if n == 0:
            Z[i, x0_] = xn
            Z[i, xb_] = xn
            dm[i] = 0.0
            dm1[i] = 0.0 if xn == 0.0 else NAN
            continue
        x0 = Z[i, x0_]
        if n == 1:
            i1: cython.double = local_prev * x0 + local_new * xn
            d = (i1 - tau_coef * x0) / dt + sigma_coef * x0
            Z[i, xa_] = x0
            Z[i, xb_] = xn
            Z[i, ib_] = i1
            Z[i, d_] = d
            dm[i] = i1
            dm1[i] = d
            continue
        xa: cython.double = Z[i, xa_]
        xb: cython.double = Z[i, xb_]
        ia: cython.double = Z[i, ia_]
        ib: cython.double = Z[i, ib_]
        acc = 0.0
        for j in range(P):
            h = E[j] * Z[i, j] + c2[j] * xa + c1[j] * xb
            Z[i, j] = h
            acc += wf[j] * h
        i_n: cython.double = acc + local_prev * xb + local_new * xn
        d = (1.5 * i_n - 2.0 * ib + 0.5 * ia) / dt
        Z[i, xa_] = xb
        Z[i, xb_] = xn
        Z[i, ia_] = ib
        Z[i, ib_] = i_n
        Z[i, d_] = d
        dm[i] = i_n
        if x0 != 0.0:
            if kappa == 0.0:
                kappa = singular_coef(n, nu, tau_coef, sigma_coef, dt)
            d += kappa * x0
        dm1[i] = d


@cython.boundscheck(False)
@cython.wraparound(False)
@cython.initializedcheck(False)
@cython.cdivision(True)
def run(
    x0: cython.double[::1], tau: cython.double[::1], m: cython.double[::1], dd: cython.double[::1],
    w_bg: cython.double, cur: cython.double[::1], tau_d: cython.double[::1], dt: cython.double,
    Z: cython.double[:, ::1], E: cython.double[::1], c1: cython.double[::1], c2: cython.double[::1],
    wf: cython.double[::1], scal: cython.double[::1], xs: cython.double[::1],
    dm: cython.double[::1], dm1: cython.double[::1], steps: cython.Py_ssize_t,
):
    x: _S10_ = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6], x0[7], x0[8], x0[9])
    tv: _V3_ = (tau[0], tau[1], tau[2])
    mv: _V5_ = (m[0], m[1], m[2], m[3], m[4])
    dv: _V5_ = (dd[0], dd[1], dd[2], dd[3], dd[4])
    cv: _V3_ = (cur[0], cur[1], cur[2])
    d: _V5_ = (tau_d[0], tau_d[1], tau_d[2], tau_d[3], tau_d[4])
    g0: _V5_
    n: cython.Py_ssize_t
    with cython.nogil:
        for n in range(steps):
            xs[0] = x[5]
            xs[1] = x[6]
            xs[2] = x[7]
            xs[3] = x[8]
            xs[4] = x[9]
            soe_advance(
                Z, n, xs, E, c1, c2, wf, scal[0], scal[1], scal[2], scal[3], scal[4], scal[5], dm, dm1
            )
            g0 = lumped(x, d, mv, dv, w_bg)
            x = rk4(x, tv, dt, mv, dv, w_bg, cv, d, g0)
    return x
'''


def _ctuple(n: int) -> str:
    return "tuple[" + ", ".join(["cython.double"] * n) + "]"


def cython_source() -> str:
    """The pure-Python-mode module, with the ctuple types spelt out."""
    return (
        _CYTHON_SOURCE.replace("_S10_", _ctuple(10)).replace("_V5_", _ctuple(5)).replace("_V3_", _ctuple(3))
    )


_SETUP = """\
from Cython.Build import cythonize
from setuptools import Extension, setup

ext = Extension("shoal_cy", ["shoal_cy.py"], extra_compile_args={flags!r})
setup(name="shoal_cy", ext_modules=cythonize([ext], language_level=3, quiet=True))
"""


def build_cython(where: Path, cflags: list[str]) -> float:
    """Write and build the Cython module in ``where``; returns the build wall time (s)."""
    (where / "shoal_cy.py").write_text(cython_source())
    (where / "setup.py").write_text(_SETUP.format(flags=cflags))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "setup.py", "build_ext", "--inplace"], cwd=where, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not list(where.glob("shoal_cy*.so")):
        sys.exit(f"bench_compilers: the Cython build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return wall


# --- child processes -------------------------------------------------------------------------

# Run with ``python -c``: import the engine, make its first call (1 step), report memory; with
# STEPS > 0 then time REPEAT full runs and save the final state, outputs and SOE memory.
_CHILD = """\
import json, sys, time
sys.path[:0] = {paths!r}
import numpy as np
t0 = time.perf_counter()
from {module} import {func} as run
t1 = time.perf_counter()
assert getattr(sys.modules[{module!r}], "COMPILED", True), "the Cython module runs interpreted"
a = dict(np.load({inputs!r}))
def call(steps):
    Z = np.zeros(({channels}, a["E"].shape[0] + 6))
    xs, dm, dm1 = np.zeros({channels}), np.zeros({channels}), np.zeros({channels})
    x = run(a["x0"], a["tau"], a["m"], a["d"], float(a["w_bg"]), a["current"], a["tau_d"],
            float(a["dt"]), Z, a["E"], a["c1"], a["c2"], a["wf"], a["scal"], xs, dm, dm1, steps)
    return np.concatenate([np.asarray(x, dtype=np.float64), dm, dm1, Z.ravel()])
call(1)
mem = {{"import": t1 - t0, "first": time.perf_counter() - t1}}
with open("/proc/self/smaps_rollup") as f:
    for line in f:
        key, _, rest = line.partition(":")
        if key in ("Rss", "Private_Dirty"):
            mem[key] = int(rest.split()[0]) / 1024
us, us_wall = float("nan"), float("nan")
if {steps} > 0:
    cpu, wall = [], []
    for _ in range({repeat}):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = call({steps})
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    us, us_wall = min(cpu) / {steps} * 1e6, min(wall) / {steps} * 1e6
    np.save({result!r}, out)
print(json.dumps({{"us": us, "us_wall": us_wall, **mem}}))
"""

_BASELINE = """\
import json
{imports}
mem = {{}}
with open("/proc/self/smaps_rollup") as f:
    for line in f:
        key, _, rest = line.partition(":")
        if key in ("Rss", "Private_Dirty"):
            mem[key] = int(rest.split()[0]) / 1024
print(json.dumps(mem))
"""


def log(text: str) -> None:
    print(f"bench_compilers: {text}", file=sys.stderr, flush=True)


def child(code: str, env: dict[str, str]) -> dict[str, float]:
    """Run ``python -c code``: the JSON it printed, with its wall and CPU (user + sys) time in s."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"bench_compilers: a child process failed:\n{proc.stderr[-4000:]}")
    got: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    return {**got, "wall": wall, "cpu": cpu}


def best_start(code: str, env: dict[str, str], repeat: int) -> dict[str, float]:
    """The fastest (by wall time) of ``repeat`` fresh processes running ``code``."""
    return min((child(code, env) for _ in range(repeat)), key=lambda r: r["wall"])


def child_env(cache: Path | None, jit: bool = True) -> dict[str, str]:
    env = dict(os.environ)
    env["SHOAL_JIT"] = "1" if jit else "0"
    if cache is not None:
        env["SHOAL_CACHE_DIR"] = str(cache)
        env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def compare(out: np.ndarray, ref: np.ndarray) -> str:
    """'bit-identical' or the largest relative difference (over the final state, outputs and memory)."""
    if out.shape == ref.shape and np.array_equal(out.view(np.uint64), ref.view(np.uint64)):
        return "bit-identical"
    if out.shape != ref.shape:
        return f"shape {out.shape} ≠ {ref.shape}"
    scale = np.maximum(np.abs(ref), np.finfo(np.float64).tiny)
    return f"max rel. diff {float(np.max(np.abs(out - ref) / scale)):.1e}"


def save_inputs(path: Path) -> int:
    """The loop's inputs as an .npz (so every child starts from the same arrays); returns P."""
    k = SOEKernel.build(-0.5, DT, 300.0)
    e, c1, c2, wf, *scal = k.packed
    m, d, w_bg = VehicleParams().packed()
    np.savez(
        path, x0=np.array(X0), tau=np.array(TAU), m=np.array(m), d=np.array(d), w_bg=np.float64(w_bg),
        current=np.array(CURRENT), tau_d=np.array(TAU_D), dt=np.float64(DT),
        E=np.array(e), c1=np.array(c1), c2=np.array(c2), wf=np.array(wf), scal=np.array(scal),
    )  # fmt: skip
    return k.P


def versions(cflags: list[str]) -> tuple[str, str]:
    import numba
    from Cython import __version__ as cython_version
    from llvmlite import binding

    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]  # the one setuptools calls
    cc = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.splitlines()
    target = getattr(numba.config, "CPU_NAME", None) or binding.get_host_cpu_name()
    nb = f"numba {numba.__version__} (LLVM target {target})"
    cy = f"Cython {cython_version}, {cc[0] if cc else 'cc'} {' '.join(cflags)}"
    return nb, cy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=200_000, help="steps per timed run (default 200000)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per engine, best taken (default 3)")
    ap.add_argument("--startup-repeat", type=int, default=5, help="fresh processes per start-up figure")
    ap.add_argument("--cold-repeat", type=int, default=3, help="fresh processes with an empty numba cache")
    ap.add_argument(
        "--cflags", default="-O2 -ffp-contract=off", help="C compiler flags for the Cython module"
    )
    args = ap.parse_args()
    if importlib.util.find_spec("Cython") is None:
        print(
            "bench_compilers: Cython is not installed; get it with: .venv/bin/pip install cython",
            file=sys.stderr,
        )
        sys.exit(2)
    cflags = args.cflags.split()
    load = os.getloadavg()
    t_start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="bench_compilers-"))
    try:
        inputs = tmp / "inputs.npz"
        p_modes = save_inputs(inputs)
        cy_dir = tmp / "cython"
        cy_dir.mkdir()
        log("building the Cython module")
        build_s = build_cython(cy_dir, cflags)
        warm_cache = tmp / "numba-cache"
        here = [str(ROOT), str(BENCH)]
        engines = {  # name: (sys.path of the child, module, function)
            "numba, project rk4_step (τ_d as constant programs)": (here, "bench_compilers", "run_project"),
            "numba, same arithmetic as Cython (constant τ_d)": (here, "bench_compilers", "run_same"),
            f"Cython pure-Python mode ({' '.join(cflags)})": ([str(cy_dir)], "shoal_cy", "run"),
        }
        rows: list[tuple[str, str, str, str, float, float, str]] = []
        starts: list[tuple[str, dict[str, float]]] = []
        ref: np.ndarray | None = None
        for i, (name, (paths, module, func)) in enumerate(engines.items()):
            is_numba = module == "bench_compilers"
            env = child_env(warm_cache if is_numba else None)
            result = tmp / f"result-{i}.npy"

            def code(
                steps: int,
                paths: list[str] = paths,
                module: str = module,
                func: str = func,
                result: Path = result,
            ) -> str:
                return _CHILD.format(
                    paths=paths, module=module, func=func, inputs=str(inputs), channels=CHANNELS,
                    steps=steps, repeat=args.repeat, result=str(result),
                )  # fmt: skip

            log(f"{name}: {args.steps} steps x {args.repeat}, then the start-up runs")
            got = child(code(args.steps), env)  # also fills the warm cache and the bytecode caches
            out = np.load(result)
            same = "reference" if ref is None else compare(out, ref)
            ref = out if ref is None else ref
            warm = best_start(code(0), env, args.startup_repeat)
            starts.append((f"{name}, warm", warm))
            if is_numba:
                colds = [child(code(0), child_env(tmp / f"cold-{i}-{j}")) for j in range(args.cold_repeat)]
                cold = min(colds, key=lambda r: r["wall"])
                starts.append((f"{name}, cold", cold))
                cold_s = f"{cold['wall']:.2f}"
            else:
                cold_s = f"build {build_s:.1f} (once)"
            us = f"{got['us']:.2f} (wall {got['us_wall']:.2f})"
            rows.append((name, us, f"{warm['wall']:.2f}", cold_s, warm["Rss"], warm["Private_Dirty"], same))
        baselines = {
            "baseline: numpy only": ("import numpy", True),
            "baseline: numpy + numba (import only)": ("import numpy, numba", True),
            "baseline: project modules interpreted (SHOAL_JIT=0: numpy, scipy)": (
                "import numpy, vehicle.model, vehicle.fractional", False,
            ),
        }  # fmt: skip
        log("baselines")
        for name, (imports, jit) in baselines.items():
            base = best_start(
                _BASELINE.format(imports=imports), child_env(warm_cache, jit), args.startup_repeat
            )
            starts.append((name, base))
            rows.append((name, "–", f"{base['wall']:.2f}", "–", base["Rss"], base["Private_Dirty"], "–"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    total = time.perf_counter() - t_start
    nb, cy = versions(cflags)
    print(
        f"# bench_compilers: one RK4 step of the 10-state model (4 × lumped + deriv, constant τ and τ_d) "
        f"+ soe_advance on {CHANNELS} channels, P = {p_modes}, dt = {DT * 1e3:g} ms; "
        f"{args.steps} steps inside compiled code"
    )
    print(f"# python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores; {nb}; {cy}")
    print(
        f"# µs per step: thread CPU time (wall time in brackets), best of {args.repeat}; start-up: wall "
        f"time of a fresh `python -c` importing the engine and making its first call (1 step), best of "
        f"{args.startup_repeat}, numba cache warm; cold: empty numba cache, best of {args.cold_repeat}; "
        f"memory of the warm process after its first call"
    )
    print(
        f"# load average {load[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; took {total:.0f} s"
    )
    print(
        "| engine | µs per step (subset) | start-up, warm (s) | start-up, cold (s) | Rss (MiB) "
        "| Private_Dirty (MiB) | same result |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, us, warm_s, cold_s, rss, dirty, same in rows:
        print(f"| {name} | {us} | {warm_s} | {cold_s} | {rss:.1f} | {dirty:.1f} | {same} |")
    print()
    print(
        "Note: the project-path row evaluates τ_d through the disturbance programs (2 calls of "
        "disturbance_at per step, each running 5 one-constant programs); the other two rows take "
        "τ_d as 5 constants, so they do exactly the same floating-point operations in the same order."
    )
    print()
    print(
        "# where the start-up goes: the fastest process of each kind; import and first call timed inside it"
    )
    print("| process | wall (s) | CPU, user + sys (s) | engine import (s) | first call (s) |")
    print("|---|---|---|---|---|")
    for name, r in starts:
        imp = f"{r['import']:.2f}" if "import" in r else "–"
        first = f"{r['first']:.2f}" if "first" in r else "–"
        print(f"| {name} | {r['wall']:.2f} | {r['cpu']:.2f} | {imp} | {first} |")


if __name__ == "__main__":
    main()
