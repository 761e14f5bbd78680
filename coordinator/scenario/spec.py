"""Scenario files: strict TOML → frozen dataclasses (docs/design.md §9).

An unknown key, a wrong type or an out-of-range value is a ``ScenarioError`` that names the key
path (e.g. ``case1.toml: run.duration: must be > 0, got -1``) and what is allowed; nothing runs.
``--set section.key=value`` overrides are applied to the raw table before validation, so they
are checked exactly like the file.

Defaults follow docs/math.md §11. The resolved scenario (every default filled in) is written back as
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

import numpy as np

from channel.emulation import MAX_PAYLOAD_BYTES, ChannelSpec, LinkOverride, modem_busy, on_air_bytes
from channel.medium import SLOTTED, airtime_steps, check_tdma, opportunities, steps_of, tdma_slot_s
from channel.modem import Schedule, schedule
from coordinator.errors import ScenarioError
from coordinator.scenario.vary import VarySpec, drawn, take_replication
from vehicle.control import IsmcGains
from vehicle.formation import FormationGains
from vehicle.guidance import GuidanceGains
from vehicle.model import CHANNELS, Disturbance, DisturbancePhase, VehicleParams
from vehicle.observers import OBSERVERS, FosmoGains, Ndo, Smo
from vehicle.paths import Circle, Helix, SCurve
from vehicle.trigger import RENAMED_RULES, TriggerGains, renamed_rule

SCHEMA_VERSION = 1
PATH_TYPES: dict[str, type] = {"helix": Helix, "scurve": SCurve, "circle": Circle}


@dataclass(frozen=True, slots=True)
class RunSpec:
    """How long and how finely to run, and what to do when part of a distributed run fails.

    ``on_vehicle_loss`` is what a run does when a vehicle is lost mid-run: its process dies or
    is killed (distributed engine), or its state stops being finite (either engine):
    ``"continue"`` (default) lets the remaining vehicles run to the end without the lost one (its
    messages simply stop, as if its modem had failed; its trajectory ends with the last window
    it completed), reports the loss in ``metrics.json`` (``vehicle_loss``, ``errors``) and exits 1;
    ``"abort"`` stops every process at once, keeps what was recorded up to then and ends the run
    as failed. Either way the run log stays readable. A process that hangs as a whole is lost when
    its sealed heartbeat has been missing for 2 s; one whose main loop alone hangs, when it has not
    acked a window ``shoal run --hang-timeout`` s (default 60) after its grant.
    """

    duration: float = 200.0  # s, simulated length
    rate: int = 1000  # control steps per second: dt = 1/rate (docs/math.md §11 row 13)
    record_rate: int = 100  # Hz, telemetry samples kept for figures and metrics
    seed: int = 0
    observers: tuple[str, ...] = ("fosmo",)  # one run per observer, compared in one invocation
    engine: Literal["distributed", "inprocess"] = "distributed"  # docs/design.md §7
    on_vehicle_loss: Literal["continue", "abort"] = "continue"  # see above

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ValueError(f"duration: must be a finite number of seconds > 0, got {self.duration}")
        if self.rate <= 0:
            raise ValueError(f"rate: must be a positive number of steps per second, got {self.rate}")
        n = self.duration * self.rate
        if n < 0.5 or abs(n - round(n)) > 1e-9 * self.rate:
            raise ValueError(
                f"duration: must be a whole number (>= 1) of control steps of 1/{self.rate} s, "
                f"got {self.duration} s"
            )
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
    initial_s: float = 0.0  # path parameter at t = 0 (docs/math.md §11 row 16)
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
        if self.comm_period is not None and not self.comm_period > 0:
            raise ValueError(
                f"comm_period: must be > 0 s (or left out for the channel's), got {self.comm_period}"
            )


@dataclass(frozen=True, slots=True)
class SwitchSpec:
    """The time switch of path and formation vectors (docs/math.md §9)."""

    time: float = 150.0  # s; phase 2 from the first step with t > time
    circle_radius: float = 60.0  # m, circle tangent to the phase-1 path at the leader's s

    def __post_init__(self) -> None:
        if not self.time > 0:
            raise ValueError(f"time: must be > 0 s, got {self.time}")
        if not self.circle_radius > 0:
            raise ValueError(f"circle_radius: must be > 0 m, got {self.circle_radius}")


@dataclass(frozen=True, slots=True)
class AnalysisSpec:
    """What the analysis of a formation run covers ``[analysis]`` (``coordinator.studies.formation``)."""

    # vehicle pairs of the distance metrics and figures: "neighbours" (leader-follower and
    # formation-neighbour pairs, O(N)) or "all" (every pair, N(N-1)/2)
    pairs: Literal["neighbours", "all"] = "neighbours"


@dataclass(frozen=True, slots=True)
class ActuatorLimits:
    """Actuator limits ``[actuators]``: |τ_X| ≤ tau_max[0] N, |τ_M| ≤ tau_max[1] N·m, |τ_N| ≤ tau_max[2] N·m.

    The ISMC output is clipped to these after the control law (``vehicle.control.ismc``). Off by
    default (``None``, unlimited): the paper applies no saturation (docs/math.md §6, §11 row 33).
    """

    tau_max: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.tau_max is not None:
            for i, lim in enumerate(self.tau_max):
                if not (lim > 0 and math.isfinite(lim)):
                    raise ValueError(
                        f"tau_max: tau_max[{i}] must be a finite limit > 0 (N for X, N·m for M and N), "
                        f"got {lim}; leave tau_max out for no limit"
                    )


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
    current: tuple[float, float, float] = (0.2, 0.2, 0.15)  # m/s in I (docs/math.md §8)
    disturbance: tuple[DisturbancePhase, ...] = (DisturbancePhase(start=0.0),)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    guidance: GuidanceGains = field(default_factory=GuidanceGains)
    ismc: IsmcGains = field(default_factory=IsmcGains)
    fosmo: FosmoGains = field(default_factory=FosmoGains)
    smo: Smo = field(default_factory=Smo)
    ndo: Ndo = field(default_factory=Ndo)
    formation: FormationGains = field(default_factory=FormationGains)
    trigger: TriggerGains = field(default_factory=TriggerGains)  # when s_i is sent (vehicle.trigger)
    channel: ChannelSpec = field(default_factory=ChannelSpec)
    actuators: ActuatorLimits = field(default_factory=ActuatorLimits)
    switch: SwitchSpec | None = None
    analysis: AnalysisSpec = field(default_factory=AnalysisSpec)
    provenance: tuple[tuple[str, str], ...] = ()  # written with the resolved scenario, ignored on input

    def __post_init__(self) -> None:
        """Check what no single section can check alone; the first failed check raises, in this order."""
        self._check_header()
        self._check_vehicles()
        self._check_periods()
        self._check_links()
        self._check_medium()
        try:
            self.trigger.check(self.send_every(0) / self.run.rate)
        except ValueError as exc:
            raise ValueError(f"trigger.{str(exc).removeprefix('TriggerGains.')}") from None

    def _check_header(self) -> None:
        """The name, the schema, at least one vehicle, and the disturbance over the run."""
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", self.name):
            raise ValueError(
                f"name: must be letters, digits, '_', '-' and '.' (it names the run directory), "
                f"got {self.name!r}"
            )
        if self.schema != SCHEMA_VERSION:
            raise ValueError(
                f"schema: must be {SCHEMA_VERSION} (the schema this shoal reads), got {self.schema}"
            )
        if not self.vehicles:
            raise ValueError("vehicles: need at least one [[vehicles]] entry")
        try:
            Disturbance(self.disturbance)
        except ValueError as exc:
            raise ValueError(f"disturbance: {exc}") from None
        _check_disturbance(self.disturbance, self.run.duration)

    def _check_vehicles(self) -> None:
        """Unique names, one formation vector per path phase, the leader on the nominal path, and
        one observer for a formation."""
        seen: dict[str, int] = {}
        for i, v in enumerate(self.vehicles):
            if v.name in seen:
                raise ValueError(
                    f"vehicles[{i}].name: names must be unique, {v.name!r} is also vehicles[{seen[v.name]}]"
                )
            seen[v.name] = i
        phases = 1 if self.switch is None else 2
        for i, v in enumerate(self.vehicles):
            if len(v.iota) != phases:
                raise ValueError(
                    f"vehicles[{i}].iota: needs {phases} formation vector(s) (one per path phase, "
                    f"{'with' if self.switch else 'without'} a [switch]), got {len(v.iota)}"
                )
        for k, iota in enumerate(self.vehicles[0].iota):
            if iota != (0.0, 0.0, 0.0):
                raise ValueError(
                    f"vehicles[0].iota[{k}]: vehicles[0] is the leader and follows the nominal path: "
                    f"its iota must be [0, 0, 0] in every phase, got {list(iota)} (list the leader first)"
                )
        if len(self.vehicles) > 1 and len(self.run.observers) != 1:
            raise ValueError(
                "run.observers: a formation run uses one observer on every vehicle, need exactly one, "
                f"got {list(self.run.observers)}"
            )

    def _check_periods(self) -> None:
        """The channel's and every vehicle's comm period: whole numbers of control steps."""
        rate = self.run.rate
        try:
            self.channel.period_steps(rate)
        except ValueError:
            raise ValueError(
                f"channel.comm_period: must be a whole number of control steps (1/{rate} s), "
                f"got {self.channel.comm_period} s"
            ) from None
        for i, v in enumerate(self.vehicles):
            try:
                self.send_every(i)
            except ValueError:
                raise ValueError(
                    f"vehicles[{i}].comm_period: must be a whole number of control steps (1/{rate} s), "
                    f"got {v.comm_period} s"
                ) from None

    def _check_links(self) -> None:
        """Every link of the topology and of the per-link settings between vehicles that exist."""
        n = len(self.vehicles)
        named = [
            *(("channel.topology", link) for link in self.channel.topology),
            *(("channel.per_link", (o.src, o.dst)) for o in self.channel.per_link),
        ]
        for key, (src, dst) in named:
            if max(src, dst) >= n:
                raise ValueError(
                    f"{key}: link {(src, dst)} names a vehicle the scenario lacks: "
                    f"vehicle indices must lie in 0..{n - 1}"
                )

    def _check_medium(self) -> None:
        """A shared medium: one slot per vehicle, slots (TDMA, slotted ALOHA) of whole steps that hold
        a frame (channel.medium)."""
        medium, n, rate = self.channel.medium, len(self.vehicles), self.run.rate
        if medium.slots and len(medium.slots) != n:
            raise ValueError(
                f"channel.medium.slots: must give one slot per vehicle ({n}), got {list(medium.slots)}"
            )
        if medium.access not in SLOTTED:
            return
        try:
            if medium.slot_s > 0:
                steps_of(medium.slot_s, rate, "slot_s")
        except ValueError as exc:
            raise ValueError(f"channel.medium.{exc}") from None
        model = self.channel.link_model()
        try:
            check_tdma(medium, model, on_air_bytes(model, MAX_PAYLOAD_BYTES), self.extent_m())
        except ValueError as exc:
            raise ValueError(f"channel.medium.{str(exc).removeprefix('MediumSpec.')}") from None

    def extent_m(self) -> float:
        """The formation's extent: the largest distance between two vehicles' formation vectors in
        any phase (m), the worst-case distance a TDMA slot must cover."""
        phases = len(self.vehicles[0].iota)
        return max(
            (
                math.dist(a.iota[p], b.iota[p])
                for p in range(phases)
                for a in self.vehicles
                for b in self.vehicles
            ),
            default=0.0,
        )

    def opportunities(self, i: int) -> np.ndarray:
        """The steps at which vehicle i may transmit: with periodic exchange those at which its
        modem sends a frame (``modem(i).sent``); with an event trigger every opportunity of the
        access scheme, on independent links only those at which its longest frame still ends
        within the run (``trigger_busy_steps``)."""
        opps = self.access_opportunities(i)
        if self.trigger.rule == "periodic":
            return self.modem(i).sent
        return opps[opps + self.trigger_busy_steps(i) <= self.run.steps]

    def modem(self, i: int) -> Schedule:
        """Vehicle i's frames under periodic exchange (``channel.modem.schedule``): a message comes
        due at each of its access opportunities, and its modem sends one frame at a time."""
        busy = modem_busy(self.channel, i, self.run.rate)
        return schedule(self.access_opportunities(i), busy, self.run.steps)

    def trigger_busy_steps(self, i: int) -> int:
        """With an event trigger on independent links, the steps the longest frame vehicle i can
        send in the run keeps its modem busy (its sequence numbers stay below its number of
        opportunities; ``emulation.modem_busy``); 0 otherwise. On a shared medium every scheme's
        opportunities are already at least a frame's airtime apart (docs/channels.md §13)."""
        if self.trigger.rule == "periodic" or self.channel.medium.shared:
            return 0
        last = max(len(self.access_opportunities(i)) - 1, 0)
        return modem_busy(self.channel, i, self.run.rate)(last)

    def vehicle_trigger(self, i: int) -> TriggerGains:
        """The event trigger as vehicle i runs it: its minimum interval at least
        ``trigger_busy_steps(i)``, so that no event comes due while its modem still transmits
        (``channel.modem``)."""
        busy = self.trigger_busy_steps(i) / self.run.rate
        if busy <= self.trigger.min_interval_s:
            return self.trigger
        return replace(self.trigger, min_interval_s=busy)

    def access_opportunities(self, i: int) -> np.ndarray:
        """The steps at which vehicle i may transmit under the access scheme
        (``channel.medium.opportunities``). On a shared
        medium with ``listen = "leader"`` only the leader transmits, in a TDMA cycle of one slot: no
        receiver takes the followers' messages (docs/channels.md §15), so they send none."""
        busy, medium, n = 0, self.channel.medium, len(self.vehicles)
        if medium.shared and self.channel.listen == "leader":
            if i > 0:
                return np.empty(0, dtype=np.int64)
            n = 1
        if medium.shared:
            model = self.channel.link_model()
            size = on_air_bytes(model, MAX_PAYLOAD_BYTES)
            busy = airtime_steps(model, size, self.run.rate)
            medium = replace(medium, slot_s=tdma_slot_s(medium, model, size, self.extent_m(), self.run.rate))
        run = self.run
        return opportunities(medium, i, n, self.send_every(i), run.rate, run.steps, run.seed, busy)

    def send_every(self, i: int) -> int:
        """Vehicle i's send period in control steps (its own comm_period or the channel's)."""
        period = self.vehicles[i].comm_period
        spec = self.channel if period is None else replace(self.channel, comm_period=period)
        return spec.period_steps(self.run.rate)


def _check_disturbance(phases: tuple[DisturbancePhase, ...], duration: float) -> None:
    """Each disturbance expression must give a finite number over its phase of the run.

    ``check_expression`` accepts only arithmetic, but arithmetic can still fail (``1/0``,
    ``sqrt(t - 100)`` before 100 s, ``exp(t)`` late in a run, ``(-1)**0.5``, ``1e999``); such an
    expression is refused here, at up to 201 instants of its phase, rather than mid-run.
    """
    for k, ph in enumerate(phases):
        t0 = ph.start
        t1 = phases[k + 1].start if k + 1 < len(phases) else duration
        if t0 >= duration:
            continue
        t1 = min(t1, duration)
        times = [t0 + (t1 - t0) * i / 200 for i in range(201)]
        for ch in CHANNELS:
            text = getattr(ph, f"tau_{ch}")
            fn = Disturbance((DisturbancePhase(start=0.0, **{f"tau_{ch}": text}),))
            for t in times:
                try:
                    value = fn(t)[CHANNELS.index(ch)]
                    bad = None if math.isfinite(value) else f"gives {value}"
                except (ArithmeticError, ValueError, TypeError) as exc:
                    bad = f"fails ({type(exc).__name__}: {exc})"
                if bad is not None:
                    raise ValueError(
                        f"disturbance[{k}].tau_{ch}: must give a finite number over its phase "
                        f"[{t0:g}, {t1:g}) s, but {text!r} {bad} at t = {t:g} s"
                    )


# --- generic strict builder ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Range:
    """An allowed interval for a number (or every entry of an array of numbers)."""

    lo: float
    hi: float = math.inf
    lo_closed: bool = False

    def holds(self, x: float) -> bool:
        return (x >= self.lo if self.lo_closed else x > self.lo) and x < self.hi

    def __str__(self) -> str:
        if self.hi == math.inf:
            return f"{'>=' if self.lo_closed else '>'} {self.lo:g}"
        return f"lie in {'[' if self.lo_closed else '('}{self.lo:g}, {self.hi:g})"


# Ranges the parameter classes of vehicle/ check without naming the key precisely (or at all);
# the builder checks them first, so the error names the key and the allowed range.
_RANGES: dict[type, dict[str, _Range]] = {
    FosmoGains: {"e1": _Range(0.0, 1.0), "e2": _Range(1.0)},  # docs/math.md §4, eq. 19: 0 < e1 < 1 < e2
    FormationGains: {"k_delta": _Range(0.0), "delta_s": _Range(0.0)},  # docs/math.md §7.3
    VehicleParams: {"m": _Range(0.0), "d": _Range(0.0, lo_closed=True), "w_bg": _Range(0.0, lo_closed=True)},
}


def _check_ranges(cls: type, kwargs: dict[str, Any], prefix: str) -> None:
    for key, rng in _RANGES.get(cls, {}).items():
        if key not in kwargs:
            continue
        value = kwargs[key]
        items = enumerate(value) if isinstance(value, tuple) else [(None, value)]
        for i, x in items:
            if not rng.holds(x):
                where = prefix + key + ("" if i is None else f"[{i}]")
                raise ScenarioError(f"{where}: must {'be ' if rng.hi == math.inf else ''}{rng}, got {x}")
    for key in ("outages",) if cls in (ChannelSpec, LinkOverride) else ():
        for i, (t1, t2) in enumerate(kwargs.get(key, ())):
            if not t2 > t1:
                raise ScenarioError(
                    f"{prefix}{key}[{i}]: [t_start_s, t_end_s]: t_end_s must be > t_start_s, got {[t1, t2]}"
                )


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
        if where == "trigger.rule" and value in RENAMED_RULES:
            raise ScenarioError(f"{where}: {renamed_rule(value)}")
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
        raise ScenarioError(f"{where or 'top level'}: missing required keys {missing}; these must be given")
    _check_ranges(cls, kwargs, prefix)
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
    if not isinstance(kind, str) or kind not in PATH_TYPES:
        raise ScenarioError(f"{where}.type: must be one of {sorted(PATH_TYPES)}, got {kind!r}")
    obj = build(PATH_TYPES[kind], raw, where)
    _check_path(obj, where)
    params = tuple((f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj))
    return PathSpec(kind, params)


def _check_path(path: Helix | SCurve | Circle, where: str) -> None:
    """The path angles need a horizontal tangent (docs/math.md §2.1): refuse a vertical or point path.

    Sampled at s = 0, 0.5, …, 100; the paths of ``vehicle.paths`` are periodic or linear in s.
    """
    for i in range(201):
        s = 0.5 * i
        try:
            g = path.geometry(s)
            ok = all(map(math.isfinite, (*g.p, g.psi, g.theta, g.dpsi_ds, g.dtheta_ds, g.rho)))
        except (ArithmeticError, ValueError):
            ok = False
        if not ok:
            params = ", ".join(f"{f.name} = {getattr(path, f.name)}" for f in dataclasses.fields(path))
            raise ScenarioError(
                f"{where}: the path has no horizontal direction at s = {s:g} ({params}); "
                "it must move horizontally everywhere (nonzero radius, omega or along)"
            )


def from_dict(raw: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a parsed TOML table into a ``Scenario``; errors are prefixed by ``source``.

    A ``[vary]`` section and ``run.replication`` (``coordinator.scenario.vary``) are taken out
    first and the rest validated; then, unless there is neither (or only replication 0), that
    replication's draws go into the resolved table (``to_toml``), which is validated again: the ``Scenario``
    holds the drawn values (its provenance says which replication of which ``[vary]``)."""
    try:
        raw, table, k = take_replication(raw)
        sc = _validated(raw)
        if table is None and k == 0:
            return sc
        spec = None if table is None else build(VarySpec, table, "vary")
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    try:
        sc = _validated(drawn(tomllib.loads(to_toml(sc)), spec, k))
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: replication {k} of [vary] gives an invalid scenario: {exc}") from None
    prov = (("replication", str(k)),) + (() if spec is None else (("vary", spec.describe()),))
    return replace(sc, provenance=prov)


def _validated(raw: dict[str, Any]) -> Scenario:
    raw = dict(raw)
    path = _build_path(raw.pop("path", {"type": "helix"}), "path")
    raw.pop("provenance", None)
    return _scenario_with_path(raw, path)


def _scenario_with_path(raw: dict[str, Any], path: PathSpec) -> Scenario:
    hints = typing.get_type_hints(Scenario)
    allowed = {f.name for f in dataclasses.fields(Scenario)} - {"path", "provenance"}
    if extra := sorted(set(raw) - allowed):
        raise ScenarioError(f"top level: unknown keys {extra}; allowed {sorted(allowed | {'path'})}")
    for req in ("name", "run", "vehicles"):
        if req not in raw:
            raise ScenarioError(f"top level: missing required key {req!r}; need name, [run] and [[vehicles]]")
    kwargs = {k: _convert(v, hints[k], k) for k, v in raw.items()}
    try:
        return Scenario(path=path, **kwargs)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


_TOML_HINTS = {
    "Invalid value": "expected a number, a quoted string, true/false, a date, [array] or {inline table}",
    "Cannot overwrite a value": "each key must be given once per table",
    "Cannot declare": "each [table] must be declared once ([[name]] for an array of tables)",
}


def toml_error(exc: tomllib.TOMLDecodeError) -> str:
    """One line: ``line L, column C: not valid TOML: <what>; <hint>`` from tomllib's message."""
    msg = str(exc).splitlines()[0] if str(exc) else "parse error"
    m = re.fullmatch(r"(.*) \(at line (\d+), column (\d+)\)", msg)
    where, what = (f"line {m.group(2)}, column {m.group(3)}: ", m.group(1)) if m else ("", msg)
    if not m and (e := re.fullmatch(r"(.*) \(at end of document\)", msg)):
        where, what = "at the end of the document: ", e.group(1)
    hint = next((h for k, h in _TOML_HINTS.items() if what.startswith(k)), "the file must be TOML 1.0")
    return f"{where}not valid TOML: {what}; {hint}"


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
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such scenario file") from None
    except UnicodeDecodeError as exc:
        line = p.read_bytes()[: exc.start].count(b"\n") + 1
        raise ScenarioError(
            f"{p.name}: line {line}: not valid TOML: must be UTF-8 text ({exc.reason})"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the scenario file: {exc.strerror or exc}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p.name}: {toml_error(exc)}") from None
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


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table (e.g. one [[channel.links]] entry)
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(sc: Scenario) -> str:
    """Serialise a resolved scenario to TOML (scalars first, then tables, then arrays of tables)."""
    d = to_dict(sc)
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    arrays: list[tuple[str, list[dict[str, Any]]]] = []
    for k, v in d.items():
        if v is None or (isinstance(v, dict) and v and all(x is None for x in v.values())):
            continue  # an optional section left out, or one with every value at its None default
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{k} = {toml_value(v)}")
    for k, t in tables:
        lines += ["", f"[{k}]"] + [f"{kk} = {toml_value(vv)}" for kk, vv in t.items() if vv is not None]
    for k, arr in arrays:
        for item in arr:
            lines += ["", f"[[{k}]]"] + [
                f"{kk} = {toml_value(vv)}" for kk, vv in item.items() if vv is not None
            ]
    return "\n".join(lines) + "\n"
