"""Scenarios: a built-in name or a TOML file, loaded with overrides the way ``shoal run --set``
applies them.

An override is a dotted key of the scenario file and its value, e.g. ``{"run.duration": 5.0,
"channel.model": "acoustic", "vehicles.1.speed": 2.0}``; each becomes the command line's
``KEY=VALUE`` (the value written as TOML) and is checked exactly like the file.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from typing import Any

from coordinator.errors import ScenarioError
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import (
    Scenario,
    apply_override,
    from_dict,
    load,
    parse_override,
    to_toml,
    toml_value,
)
from shoal.errors import as_the_command_line_says

Overrides = Mapping[str, Any]  # {"section.key": value}: str, int, float, bool, or lists and tables of them


def override_texts(overrides: Overrides | None) -> list[str]:
    """``{"run.duration": 5.0}`` → ``["run.duration=5.0"]``: the command line's ``--set`` form."""
    texts = []
    for key, value in (overrides or {}).items():
        try:
            texts.append(f"{key}={toml_value(list(value) if isinstance(value, tuple) else value)}")
        except TypeError as exc:
            raise ScenarioError(f"--set {key}: {exc}") from None
    return texts


def load_scenario(name_or_path: str | os.PathLike[str], set: Overrides | None = None) -> Scenario:
    """The scenario ``name_or_path`` (a TOML file, else a built-in name such as ``case1`` or
    ``case2``) with the overrides ``set`` applied first, as ``shoal run NAME --set KEY=VALUE``
    does. The result is a frozen dataclass: read its fields (``sc.run.duration`` in s,
    ``sc.vehicles[0].name``, …), change it with ``dataclasses.replace`` or by loading again with
    ``set=``. A bad name, file, key or value raises ``ScenarioError`` with the line the command
    line prints."""
    with as_the_command_line_says():
        return load(resolve_scenario_path(os.fspath(name_or_path)), override_texts(set))


def with_overrides(sc: Scenario, overrides: list[str]) -> Scenario:
    """``sc`` with ``--set`` overrides applied to its resolved TOML and checked again (errors name
    the scenario, ``<name>: <key>: …``); ``sc`` itself when there are none."""
    if not overrides:
        return sc
    raw = tomllib.loads(to_toml(sc))
    for text in overrides:
        apply_override(raw, *parse_override(text))
    return from_dict(raw, sc.name)


def scenario_of(scenario: Scenario | str | os.PathLike[str], overrides: list[str]) -> Scenario:
    """A ``Scenario`` as given, or loaded from a name or path as ``load_scenario`` does, with
    ``overrides`` (``--set`` texts) applied."""
    if isinstance(scenario, Scenario):
        return with_overrides(scenario, overrides)
    if isinstance(scenario, str | os.PathLike):
        return load(resolve_scenario_path(os.fspath(scenario)), overrides)
    raise ScenarioError(
        f"a scenario must be a Scenario, a built-in name or a path, got {type(scenario).__name__}"
    )
