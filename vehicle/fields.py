"""The recorded fields: one table of what every recorded row holds, in order, with units.

A vehicle records a row every ``record_every`` steps, with the values at t_k before the step
(docs/outputs.md §1, symbols, frames and signs in docs/math.md §1–§7). :data:`RECORDED` is the one
definition of that row: the compiled window (``vehicle.member.run_window``) writes its columns at
the offsets below, the telemetry blocks carry the rows in this order, the run header names them,
and the run record (``vehicle.trajectory.Trajectory``), the view, the live view and the export
take their units and descriptions from it.

A leaf module (no numba, no transport): the kernels compile its integer offsets in as constants.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RecordedField:
    """One column of a recorded row: its name, its unit ("1": dimensionless) and what it holds."""

    name: str
    unit: str
    description: str


def _vec(names: str, unit: str, description: str) -> tuple[RecordedField, ...]:
    return tuple(RecordedField(n, unit, description.format(n)) for n in names.split())


_ACCEL = (("u", "m/s^2"), ("v", "m/s^2"), ("w", "m/s^2"), ("q", "rad/s^2"), ("r", "rad/s^2"))

VEHICLE_RECORDED: tuple[RecordedField, ...] = (
    RecordedField("t", "s", "simulated time t_k, the values before the step"),
    *_vec("x y z", "m", "position {} in the NED frame"),
    RecordedField("theta", "rad", "pitch angle"),
    RecordedField("psi", "rad", "yaw angle"),
    *_vec("u v w", "m/s", "body velocity {}"),
    RecordedField("q", "rad/s", "pitch rate"),
    RecordedField("r", "rad/s", "yaw rate"),
    RecordedField("s", "1", "path parameter"),
    *_vec("xe ye ze", "m", "path-following error {} in the path frame"),
    *_vec("xf yf zf", "m", "path point {} in the NED frame"),
    RecordedField("alpha_hat", "rad", "adaptive attack angle estimate"),
    RecordedField("beta_hat", "rad", "adaptive drift angle estimate"),
    RecordedField("u_d", "m/s", "desired surge speed"),
    RecordedField("q_d", "rad/s", "desired pitch rate"),
    RecordedField("r_d", "rad/s", "desired yaw rate"),
    RecordedField("tau_X", "N", "surge force"),
    RecordedField("tau_M", "N*m", "pitch moment"),
    RecordedField("tau_N", "N*m", "yaw moment"),
    *(RecordedField(f"G_{c}", u, f"true lumped term of the {c} channel") for c, u in _ACCEL),
    *(RecordedField(f"Gh_{c}", u, f"estimate of the lumped term of the {c} channel") for c, u in _ACCEL),
)
"""The fields of one vehicle alone (a single-vehicle run records these)."""

RECORDED: tuple[RecordedField, ...] = (
    *VEHICLE_RECORDED,
    RecordedField("s_hat_l", "1", "the follower's estimate of the leader's path parameter"),
    RecordedField("s_tilde", "1", "coordination error: the leader's estimated s minus this vehicle's s"),
    RecordedField("aoi", "s", "age of information of the leader's last message"),
)
"""Every recorded field, in the order of a recorded row (a formation member records all of them)."""

FIELDS = tuple(f.name for f in VEHICLE_RECORDED)
FORMATION_FIELDS = tuple(f.name for f in RECORDED)
ROW_FIELDS = len(RECORDED)
BY_NAME: dict[str, RecordedField] = {f.name: f for f in RECORDED}
COLUMN: dict[str, int] = {name: j for j, name in enumerate(FORMATION_FIELDS)}
TAU_NAMES = tuple(n for n in FIELDS if n.startswith("tau_"))  # τ, whose |·| maxima a run also keeps

# Where the compiled window writes each value or block of a row; a block's fields follow its first
# in the order of the table: the state x (10: x … r), e (3), p_f (3), τ (3), G (5), Ĝ (5).
COL_T = COLUMN["t"]
COL_STATE = COLUMN["x"]
COL_S = COLUMN["s"]
COL_ERROR = COLUMN["xe"]
COL_PATH_POINT = COLUMN["xf"]
COL_ALPHA_HAT = COLUMN["alpha_hat"]
COL_BETA_HAT = COLUMN["beta_hat"]
COL_U_D = COLUMN["u_d"]
COL_Q_D = COLUMN["q_d"]
COL_R_D = COLUMN["r_d"]
COL_TAU = COLUMN["tau_X"]
COL_G = COLUMN["G_u"]
COL_G_HAT = COLUMN["Gh_u"]
COL_S_HAT_L = COLUMN["s_hat_l"]
COL_S_TILDE = COLUMN["s_tilde"]
COL_AOI = COLUMN["aoi"]
