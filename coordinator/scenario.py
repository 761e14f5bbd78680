"""Scenario files: strict TOML → frozen dataclasses (DESIGN.md §9).

An unknown key, a wrong type or an out-of-range value is a ``ScenarioError`` that names the key
path (e.g. ``case1.toml: run.duration: must be > 0, got -1``) and what is allowed; nothing runs.
``--set section.key=value`` overrides are applied to the raw table before validation, so they
are checked exactly like the file.

Defaults follow PAPER.md §11. The resolved scenario (every default filled in) is written back as
TOML by ``to_toml`` and reads back to an equal ``Scenario``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, Union

from channel.emulation import ChannelSpec
from vehicle.control import IsmcGains
from vehicle.formation import FormationGains
from vehicle.guidance import GuidanceGains
from vehicle.model import Disturbance, DisturbancePhase, VehicleParams
from vehicle.observers import OBSERVERS, FosmoGains, Ndo, Smo
from vehicle.paths import Circle, Helix, SCurve

SCHEMA_VERSION = 1
PATH_TYPES: dict[str, type] = {"helix": Helix, "scurve": SCurve, "circle": Circle}


class ScenarioError(ValueError):
    """A scenario file or override is invalid; the message names the key path."""


@dataclass(frozen=True, slots=True)
class RunSpec:
    duration: float = 200.0  # s, simulated length
    rate: int = 1000  # control steps per second: dt = 1/rate (PAPER.md §11 row 13)
    record_rate: int = 100  # Hz, telemetry samples kept for figures and metrics
    seed: int = 0
    observers: tuple[str, ...] = ("fosmo",)  # one run per observer, compared in one invocation
    engine: Literal["distributed", "inprocess"] = "distributed"  # DESIGN.md §7
    on_vehicle_loss: Literal["continue", "abort"] = "continue"  # a vehicle lost mid-run (launcher)

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ValueError(f"duration: must be a finite number of seconds > 0, got {self.duration}")
        if self.rate <= 0:
            raise ValueError(f"rate: must be a positive number of steps per second, got {self.rate}")
        if self.record_rate <= 0 or self.rate % self.record_rate:
            raise ValueError(f"record_rate: must be > 0 and divide rate={self.rate}, got {self.record_rate}")
        if self.seed < 0:
            raise ValueError(f"seed: must be >= 0, got {self.seed}")
        if not self.observers:
            raise ValueError(f"observers: need at least one of {list(OBSERVERS)}")
        for o in self.observers:
            if o not in OBSERVERS:
                raise ValueError(f"observers: unknown observer {o!r}, allowed {list(OBSERVERS)}")
        if self.engine not in ("distributed", "inprocess"):
            raise ValueError(f"engine: must be 'distributed' or 'inprocess', got {self.engine!r}")
        if self.on_vehicle_loss not in ("continue", "abort"):
            raise ValueError(f"on_vehicle_loss: must be 'continue' or 'abort', got {self.on_vehicle_loss!r}")
        if len(set(self.observers)) != len(self.observers):
            raise ValueError(f"observers: listed twice in {list(self.observers)}")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    @property
    def steps(self) -> int:
        return round(self.duration * self.rate)


@dataclass(frozen=True, slots=True)
class VehicleSpec:
    name: str = "auv0"
    initial_pose: tuple[float, float, float, float, float] = (
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )  # x, y, z (m), θ, ψ (rad)
    initial_velocity: tuple[float, float, float, float, float] = (0.15, 0.0, 0.0, 0.0, 0.0)  # u, v, w, q, r
    initial_s: float = 0.0  # path parameter at t = 0 (PAPER.md §11 row 16)
    speed: float = 2.5  # m/s, desired surge (Case 1: u_d; Case 2 leader: U_l,d; unused by followers)
    iota: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)  # formation vector per path phase, m
    comm_period: float | None = None  # s, this vehicle's send period; None: the channel's comm_period

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"name: must be an identifier (letters, digits, _), got {self.name!r}")
        if abs(self.initial_pose[3]) >= math.pi / 2:
            raise ValueError(f"initial_pose: pitch must lie in (-pi/2, pi/2), got {self.initial_pose[3]}")
        if not 0 < self.speed < 20:
            raise ValueError(f"speed: must lie in (0, 20) m/s, got {self.speed}")


@dataclass(frozen=True, slots=True)
class SwitchSpec:
    """The time switch of path and formation vectors (PAPER.md §9)."""

    time: float = 150.0  # s; phase 2 from the first step with t > time
    circle_radius: float = 60.0  # m, circle tangent to the phase-1 path at the leader's s

    def __post_init__(self) -> None:
        if not self.time > 0:
            raise ValueError(f"time: must be > 0 s, got {self.time}")
        if not self.circle_radius > 0:
            raise ValueError(f"circle_radius: must be > 0 m, got {self.circle_radius}")


@dataclass(frozen=True, slots=True)
class PathSpec:
    """The nominal path: ``type`` picks the class, the other keys are its parameters."""

    type: str = "helix"
    params: tuple[tuple[str, Any], ...] = ()

    def build(self) -> Helix | SCurve | Circle:
        cls = PATH_TYPES[self.type]
        obj: Helix | SCurve | Circle = cls(**dict(self.params))
        return obj


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    run: RunSpec
    path: PathSpec
    vehicles: tuple[VehicleSpec, ...]
    schema: int = SCHEMA_VERSION
    description: str = ""
    current: tuple[float, float, float] = (0.2, 0.2, 0.15)  # m/s in I (PAPER.md §8)
    disturbance: tuple[DisturbancePhase, ...] = (DisturbancePhase(start=0.0),)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    guidance: GuidanceGains = field(default_factory=GuidanceGains)
    ismc: IsmcGains = field(default_factory=IsmcGains)
    fosmo: FosmoGains = field(default_factory=FosmoGains)
    smo: Smo = field(default_factory=Smo)
    ndo: Ndo = field(default_factory=Ndo)
    formation: FormationGains = field(default_factory=FormationGains)
    channel: ChannelSpec = field(default_factory=ChannelSpec)
    switch: SwitchSpec | None = None
    provenance: tuple[tuple[str, str], ...] = ()  # written with the resolved scenario, ignored on input

    def __post_init__(self) -> None:
        if self.schema != SCHEMA_VERSION:
            raise ValueError(f"schema: this shoal reads schema {SCHEMA_VERSION}, got {self.schema}")
        if not self.vehicles:
            raise ValueError("vehicles: need at least one [[vehicles]] entry")
        try:
            Disturbance(self.disturbance)
        except ValueError as exc:
            raise ValueError(f"disturbance: {exc}") from None
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise ValueError(f"vehicles: names must be unique, got {names}")
        phases = 1 if self.switch is None else 2
        for i, v in enumerate(self.vehicles):
            if len(v.iota) != phases:
                raise ValueError(
                    f"vehicles: vehicles[{i}].iota needs {phases} formation vector(s) (one per path phase), "
                    f"got {len(v.iota)}"
                )
        if self.vehicles[0].iota[0] != (0.0, 0.0, 0.0):
            raise ValueError(
                "vehicles: vehicles[0] is the leader and follows the nominal path: its iota must be zero"
            )
        try:
            self.channel.period_steps(self.run.rate)
        except ValueError as exc:
            raise ValueError(f"channel: {exc}") from None
        for i in range(len(self.vehicles)):
            try:
                self.send_every(i)
            except ValueError as exc:
                raise ValueError(f"vehicles: vehicles[{i}].comm_period: {exc}") from None
        named = [*self.channel.topology, *((o.src, o.dst) for o in self.channel.per_link)]
        for src, dst in named:
            if max(src, dst) >= len(self.vehicles):
                raise ValueError(f"channel: link {(src, dst)} names a vehicle the scenario lacks")

    def send_every(self, i: int) -> int:
        """Vehicle i's send period in control steps (its own comm_period or the channel's)."""
        period = self.vehicles[i].comm_period
        spec = self.channel if period is None else replace(self.channel, comm_period=period)
        return spec.period_steps(self.run.rate)


# --- generic strict builder ----------------------------------------------------------------


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_name(args[0])}"
        return f"array of {len(args)} {_type_name(args[0])}"
    if dataclasses.is_dataclass(tp):
        return "table"
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        members = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(value, members[0], where)
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ScenarioError(f"{where}: must be one of {list(allowed)}, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{where}: must be a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{where}: must be finite, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: must be an integer, got {type(value).__name__} {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: must be a string, got {type(value).__name__} {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: must be true or false, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ScenarioError(f"{where}: must be an {_type_name(tp)}, got {type(value).__name__} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{where}: must be an {_type_name(tp)}, got {len(value)} entries")
        return tuple(
            _convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if dataclasses.is_dataclass(tp):
        return build(tp, value, where)  # type: ignore[arg-type]
    raise ScenarioError(f"{where}: unsupported type {tp}")  # pragma: no cover - a programming error


def build(cls: type, raw: Any, where: str) -> Any:
    """Build dataclass ``cls`` from a TOML table, strictly; errors name ``where`` + the key."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: must be a table, got {type(raw).__name__} {raw!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    if extra := sorted(set(raw) - set(fields)):
        raise ScenarioError(f"{where or 'top level'}: unknown keys {extra}; allowed {sorted(fields)}")
    kwargs = {k: _convert(v, hints[k], prefix + k) for k, v in raw.items()}
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ScenarioError(f"{where or 'top level'}: missing required keys {missing}")
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        m = re.match(r"(?:\w+\.)?(\w+)", msg)
        loc = prefix + m.group(1) if m and m.group(1) in fields else (where or "top level")
        if m and msg[m.end() :].startswith(":"):
            msg = msg[m.end() + 1 :].strip()
        raise ScenarioError(f"{loc}: {msg}") from None


def _build_path(raw: Any, where: str) -> PathSpec:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: must be a table with a 'type' key")
    raw = dict(raw)
    kind = raw.pop("type", "helix")
    if kind not in PATH_TYPES:
        raise ScenarioError(f"{where}.type: must be one of {sorted(PATH_TYPES)}, got {kind!r}")
    obj = build(PATH_TYPES[kind], raw, where)
    params = tuple((f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj))
    return PathSpec(kind, params)


def from_dict(raw: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a parsed TOML table into a ``Scenario``; errors are prefixed by ``source``."""
    raw = dict(raw)
    try:
        path = _build_path(raw.pop("path", {"type": "helix"}), "path")
        raw.pop("provenance", None)
        return _scenario_with_path(raw, path)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _scenario_with_path(raw: dict[str, Any], path: PathSpec) -> Scenario:
    hints = typing.get_type_hints(Scenario)
    allowed = {f.name for f in dataclasses.fields(Scenario)} - {"path", "provenance"}
    if extra := sorted(set(raw) - allowed):
        raise ScenarioError(f"top level: unknown keys {extra}; allowed {sorted(allowed | {'path'})}")
    for req in ("name", "run", "vehicles"):
        if req not in raw:
            raise ScenarioError(f"top level: missing required key {req!r}")
    kwargs = {k: _convert(v, hints[k], k) for k, v in raw.items()}
    try:
        return Scenario(path=path, **kwargs)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


# --- overrides -----------------------------------------------------------------------------


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` → (["section", "key"], value); the value is read as TOML, else as a string."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected section.key=value")
    key, value = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(parts):
        raise ScenarioError(f"--set {text!r}: empty key part in {key!r}")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return parts, parsed


def apply_override(raw: dict[str, Any], parts: list[str], value: Any) -> None:
    """Set ``raw[parts...] = value``; list entries are addressed by index (``vehicles.0.speed``)."""
    node: Any = raw
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(f"--set {'.'.join(parts)}: {where}: no entry {part} (have {len(node)})")
            node = node[int(part)]
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, dict | list):
            raise ScenarioError(f"--set {'.'.join(parts)}: {where} is a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(f"--set {'.'.join(parts)}: no entry {last} (have {len(node)})")
        node[int(last)] = value
    else:
        node[last] = value


def load(path: str | Path, overrides: list[str] = ()) -> Scenario:  # type: ignore[assignment]
    """Read and validate a scenario file, with ``--set`` overrides applied first."""
    p = Path(path)
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such scenario file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    for o in overrides:
        parts, value = parse_override(o)
        apply_override(raw, parts, value)
    return from_dict(raw, p.name)


# --- resolved output -----------------------------------------------------------------------


def to_dict(sc: Scenario) -> dict[str, Any]:
    """The fully resolved scenario as plain TOML-able data (inverse of ``from_dict``)."""

    def plain(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        if isinstance(obj, tuple):
            return [plain(v) for v in obj]
        return obj

    d = plain(sc)
    d["path"] = {"type": sc.path.type, **{k: plain(v) for k, v in sc.path.params}}
    d["provenance"] = dict(sc.provenance)
    return d


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table (e.g. one [[channel.links]] entry)
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(sc: Scenario) -> str:
    """Serialise a resolved scenario to TOML (scalars first, then tables, then arrays of tables)."""
    d = to_dict(sc)
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    arrays: list[tuple[str, list[dict[str, Any]]]] = []
    for k, v in d.items():
        if v is None:  # an optional section left out
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, t in tables:
        lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in t.items() if vv is not None]
    for k, arr in arrays:
        for item in arr:
            lines += ["", f"[[{k}]]"] + [
                f"{kk} = {_toml_value(vv)}" for kk, vv in item.items() if vv is not None
            ]
    return "\n".join(lines) + "\n"
