"""A scenario as the vehicles see it: their configurations and set-ups.

Every engine builds its vehicles here, so the in-process and the distributed engine start from
the same configuration (docs/design.md §7).
"""

from __future__ import annotations

from typing import Any

from coordinator.scenario.spec import Scenario, VehicleSpec
from vehicle.agent import AgentConfig
from vehicle.formation import PathPlan
from vehicle.member import MemberConfig
from vehicle.model import Disturbance, State
from vehicle.observers import Fosmo, Observer
from vehicle.runtime import VehicleSetup


def make_observer(sc: Scenario, name: str) -> Observer:
    """The observer named ``name`` with the scenario's gains (FOSMO horizon = run length + dt)."""
    if name == "fosmo":
        return Fosmo(sc.fosmo, sc.run.dt, sc.run.duration + sc.run.dt)
    if name == "smo":
        return sc.smo
    if name == "ndo":
        return sc.ndo
    raise ValueError(f"unknown observer {name!r}")


def make_agent_config(sc: Scenario, observer: str) -> AgentConfig:
    return AgentConfig(
        rate=sc.run.rate,
        vehicle=sc.vehicle,
        current=sc.current,
        disturbance=Disturbance(sc.disturbance),
        guidance=sc.guidance,
        ismc=sc.ismc,
        observer=make_observer(sc, observer),
        tau_max=sc.actuators.tau_max,
    )


def initial_state(v: VehicleSpec) -> State:
    return (*v.initial_pose, *v.initial_velocity)


def path_plan(sc: Scenario) -> PathPlan:
    """The formation's nominal paths: the scenario's path, then after its switch the tangent circle."""
    return PathPlan(
        sc.path.build(),
        None if sc.switch is None else sc.switch.time,
        60.0 if sc.switch is None else sc.switch.circle_radius,
    )


def member_configs(sc: Scenario, observer: str) -> list[MemberConfig]:
    plan = path_plan(sc)
    return [
        MemberConfig(
            i,
            make_agent_config(sc, observer),
            plan,
            v.iota,
            sc.vehicles[0].speed,
            sc.formation,
            sc.send_every(i),
            sc.channel.estimate,
            sc.vehicle_trigger(i),
        )
        for i, v in enumerate(sc.vehicles)
    ]


def vehicle_setups(
    sc: Scenario,
    observer: str,
    checkpoint_every: float = 0.0,
    resume: dict[int, dict[str, Any]] | None = None,
) -> list[VehicleSetup]:
    """Every vehicle of ``sc`` as it takes part in a run with ``observer``; every vehicle knows
    the others' s(0) (docs/math.md §11). ``checkpoint_every``: simulated seconds between two
    checkpoints (0: none); ``resume``: each vehicle's checkpoint state to continue from."""
    prior = tuple(v.initial_s for v in sc.vehicles)
    every = sc.run.rate // sc.run.record_rate
    steps = round(checkpoint_every * sc.run.rate)
    return [
        VehicleSetup(
            cfg,
            initial_state(v),
            v.initial_s,
            sc.channel,
            prior,
            sc.run.seed,
            sc.run.steps,
            every,
            f"vehicle {v.name} ({observer})",
            steps,
            sc.opportunities(i),
            sc.modem(i) if sc.trigger.rule == "periodic" else None,
            None if resume is None else resume[i],
        )  # fmt: skip
        for i, (cfg, v) in enumerate(zip(member_configs(sc, observer), sc.vehicles, strict=True))
    ]
