"""Zenoh key expressions of a run (docs/design.md §4). Every key lives under ``shoal/<run_id>/``."""

from __future__ import annotations


def root(run_id: str) -> str:
    if not run_id or "/" in run_id or "*" in run_id:
        raise ValueError(f"run_id must be a non-empty key chunk without '/' or '*', got {run_id!r}")
    return f"shoal/{run_id}"


def path_param(run_id: str, vehicle: int) -> str:
    """Where vehicle i publishes its coordination message (only s_i)."""
    return f"{root(run_id)}/auv/{vehicle}/s"


def all_path_params(run_id: str) -> str:
    return f"{root(run_id)}/auv/*/s"


def clock(run_id: str) -> str:
    return f"{root(run_id)}/clock"


def control(run_id: str) -> str:
    return f"{root(run_id)}/control"


def ack(run_id: str, vehicle: int) -> str:
    return f"{root(run_id)}/auv/{vehicle}/ack"


def telemetry(run_id: str, vehicle: int) -> str:
    return f"{root(run_id)}/auv/{vehicle}/telemetry"


def events(run_id: str, vehicle: int) -> str:
    """A vehicle's channel-layer decisions (delivered, superseded) per window."""
    return f"{root(run_id)}/auv/{vehicle}/events"


def checkpoint(run_id: str, vehicle: int) -> str:
    """A vehicle's whole state at the start of a window, now and then (``wire.Checkpoint``)."""
    return f"{root(run_id)}/auv/{vehicle}/checkpoint"


def status(run_id: str, vehicle: int) -> str:
    """A vehicle's own failure report (e.g. a non-finite state): Control(cmd="abort", why=…)."""
    return f"{root(run_id)}/auv/{vehicle}/status"


def recorder_status(run_id: str) -> str:
    """The recorder's own failure report before it exits (e.g. its run log cannot be written):
    Control(cmd="abort", why=…)."""
    return f"{root(run_id)}/recorder/status"


def alive(run_id: str, role: str, ident: str | int = "") -> str:
    """Liveliness token of a process: ``alive/coordinator``, ``alive/recorder``, ``alive/auv/<i>``."""
    return f"{root(run_id)}/alive/{role}" + (f"/{ident}" if ident != "" else "")


def heartbeat(run_id: str, role: str, ident: str | int = "") -> str:
    """Sealed heartbeat of a process (``channel.heartbeat``): ``heartbeat/coordinator``,
    ``heartbeat/recorder``, ``heartbeat/auv/<i>``."""
    return f"{root(run_id)}/heartbeat/{role}" + (f"/{ident}" if ident != "" else "")


def everything(run_id: str) -> str:
    return f"{root(run_id)}/**"
