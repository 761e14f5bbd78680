"""shoal as a Python library: load a scenario, run it, read a run, sweep a grid (docs/api.md).

    import shoal

    sc = shoal.load_scenario("case2", set={"run.duration": 5.0})   # a frozen dataclass
    run = shoal.run(sc)                                             # what `shoal run case2` does
    run.trajectory("f1")["s_tilde"]                                 # a pandas Series over t (s)
    run.events, run.metrics, run.figures()
    shoal.open_run("runs/case2-20250101-120000")                    # a run the command line made
    shoal.sweep("my_sweep.toml")                                    # results.csv as a DataFrame

A thin layer over the command line's own functions (``coordinator``): the same runs, files and
one-line errors (``ScenarioError``). Importing it loads the scenario types, not the engines,
matplotlib or pandas, and changes no process-wide state.
"""

from __future__ import annotations

from coordinator.scenario.provenance import version
from coordinator.scenario.spec import Scenario
from shoal.errors import ScenarioError
from shoal.runs import Run, open_run, run
from shoal.scenarios import load_scenario
from shoal.sweeps import sweep

__version__ = version("shoal")
__all__ = ["Run", "Scenario", "ScenarioError", "__version__", "load_scenario", "open_run", "run", "sweep"]
