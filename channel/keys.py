"""Zenoh key expressions of a run (DESIGN.md §4). Every key lives under ``shoal/<run_id>/``."""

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
