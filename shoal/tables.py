"""A run's recorded arrays as pandas DataFrames, with the units and descriptions of
``vehicle.fields`` (trajectories) and the names of ``channel.events`` (channel events).

pandas is imported when a table is made, not with ``shoal``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from channel.events import Outcome
from vehicle.fields import BY_NAME

if TYPE_CHECKING:
    import pandas as pd

EVENT_COLUMNS = ("variant", "receiver", "src", "src_index", "seq", "t_sent", "step", "outcome", "delay")
EVENT_UNITS = {
    "variant": "", "receiver": "", "src": "", "src_index": "1", "seq": "1", "t_sent": "s",
    "step": "control step", "outcome": "", "delay": "s",
}  # fmt: skip
EVENT_DESCRIPTIONS = {
    "variant": "the run: the observer (Case 1) or the speed-law variant (Case 2)",
    "receiver": "the vehicle that logged the event: the receiver, or for 'waited' the sender",
    "src": "the sending vehicle's name",
    "src_index": "the sending vehicle's index in the scenario",
    "seq": "the message's sequence number",
    "t_sent": "when the message was sent",
    "step": "the control step it was decided at (delivered, superseded, dropped) or sent (waited)",
    "outcome": "what happened to it: " + ", ".join(o.label for o in Outcome),
    "delay": "the channel delay the model gave it (also if dropped); waited: how long it waited",
}


def trajectory_frame(arrays: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """One vehicle's recorded arrays (``t`` and the fields of ``vehicle.fields.RECORDED``) as a
    DataFrame indexed by ``t`` (s), one column per other field in recorded order; ``attrs["units"]``
    and ``attrs["descriptions"]`` map every field (``t`` too) to its unit and description."""
    import pandas as pd

    df = pd.DataFrame({k: v for k, v in arrays.items() if k != "t"}, index=pd.Index(arrays["t"], name="t"))
    df.attrs["units"] = {k: BY_NAME[k].unit for k in arrays}
    df.attrs["descriptions"] = {k: BY_NAME[k].description for k in arrays}
    return df


def events_frame(events: Mapping[str, Mapping[str, np.ndarray]], vehicles: Sequence[str]) -> pd.DataFrame:
    """Channel events ``{variant: {receiver: structured array of channel.events.EVENT_DTYPE}}`` as
    one DataFrame of ``EVENT_COLUMNS`` (in variant, receiver and logged order), ``src`` as the
    sender's name and ``outcome`` as its ``Outcome`` label; ``attrs`` as ``trajectory_frame``'s."""
    import pandas as pd

    names = np.array(vehicles, dtype=object)
    labels = np.array([o.label for o in Outcome], dtype=object)
    parts = [
        pd.DataFrame(
            {
                "variant": variant,
                "receiver": receiver,
                "src": names[ev["src"]],
                "src_index": ev["src"],
                "seq": ev["seq"],
                "t_sent": ev["t_sent"],
                "step": ev["step"],
                "outcome": labels[ev["outcome"]],
                "delay": ev["delay"],
            },
            columns=list(EVENT_COLUMNS),
        )  # fmt: skip
        for variant, by_receiver in events.items()
        for receiver, ev in by_receiver.items()
    ]
    df = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(EVENT_COLUMNS))
    df.attrs["units"] = dict(EVENT_UNITS)
    df.attrs["descriptions"] = dict(EVENT_DESCRIPTIONS)
    return df
