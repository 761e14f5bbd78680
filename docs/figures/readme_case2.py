"""The figure docs/figures/readme_case2.png of the README: a Case 2 run at a glance.

    make readme-figure            # runs Case 2 into runs/readme-case2, then this script
    .venv/bin/python docs/figures/readme_case2.py RUN_DIR

RUN_DIR is the run directory of a formation run of ``shoal run``; the figure is
``coordinator.studies.formation.overview``'s: the formation in 3-D and the followers' true
coordination error s_l − s_f.
"""

from __future__ import annotations

import sys
from pathlib import Path

from coordinator.studies.formation.overview import readme_figure


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit("usage: readme_case2.py RUN_DIR")
    print(readme_figure(Path(sys.argv[1]), Path(__file__).with_suffix(".png")))


if __name__ == "__main__":
    main()
