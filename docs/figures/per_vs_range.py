"""The figure docs/figures/per_vs_range.png of docs/channels.md §8.1: PER against range.

    .venv/bin/python docs/figures/per_vs_range.py

The worked example of docs/channels.md §8 (25 kHz, 5 kHz band, 4800 bps, practical spreading,
shipping 0.5, wind 5 m/s, 32-byte frames) with SL 180 dB and 165 dB, non-coherent FSK instead of
BPSK, and per-packet Rayleigh and Rician (K = 10) fading (their mean PER, ``channel.budget``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from channel.budget import link_budget
from channel.phy import PhyParams

SETTINGS = {
    "BPSK, SL 180 dB (worked example)": PhyParams(),
    "BPSK, SL 165 dB": PhyParams(source_level_db=165.0),
    "FSK, SL 180 dB": PhyParams(modulation="fsk"),
    "BPSK, SL 180 dB, Rician K = 10": PhyParams(fading="rician", rician_k=10.0),
    "BPSK, SL 180 dB, Rayleigh": PhyParams(fading="rayleigh"),
}


def main() -> None:
    ranges = np.linspace(1000.0, 9000.0, 161)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for label, params in SETTINGS.items():
        rows = link_budget(params, 4800.0, 256, ranges.tolist())
        ax.plot(ranges / 1000.0, [r.per for r in rows], label=label)
    ax.set_xlabel("range (km)")
    ax.set_ylabel("packet error rate")
    ax.set_title("Sonar equation: 25 kHz, 5 kHz band, 4800 bps, 32-byte frames, k = 1.5")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    out = Path(__file__).with_suffix(".png")
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
