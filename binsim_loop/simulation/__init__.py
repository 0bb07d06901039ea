"""Simulations: scenes, strategies, the closed loop, run records, batches, statistics, figures.

- `scenes`: what the head hears and where it stands (`AudioScene`, `ModelScene`);
- `strategies`: how it chooses its motion (`NStep`, `Static`, `Random`, `RotateToward`);
- `loop`: decide, move, listen, update (`run_loop`);
- `experiment`: an experiment built in code over many seeds (`run_seeds`);
- `build`, `checks`, `scene`: from a scenario file to those objects, checked, and run;
- `streaming`: scripted renders, block by block;
- `records`: the run record and its identity; `memo`: what runs share;
- `batch`: seeded runs of scenario files on local processes or Dask, saved and resumed;
- `stats`, `figures`: statistics over runs, the paper's figures.
"""

from binsim_loop._lazy import lazy_exports

#: Public name → the module that defines it (imported on first use).
_EXPORTS = {
    "AudioScene": "binsim_loop.simulation.scenes",
    "Decision": "binsim_loop.simulation.strategies",
    "Experiment": "binsim_loop.simulation.experiment",
    "ModelScene": "binsim_loop.simulation.scenes",
    "NStep": "binsim_loop.simulation.strategies",
    "Random": "binsim_loop.simulation.strategies",
    "RotateToward": "binsim_loop.simulation.strategies",
    "RunRecord": "binsim_loop.simulation.records",
    "RunResult": "binsim_loop.simulation.loop",
    "SourcesRecord": "binsim_loop.simulation.sources",
    "Static": "binsim_loop.simulation.strategies",
    "prior_from_scenario": "binsim_loop.simulation.build",
    "render_scenario": "binsim_loop.simulation.streaming",
    "run_loop": "binsim_loop.simulation.loop",
    "run_scenario": "binsim_loop.simulation.scene",
    "run_seeds": "binsim_loop.simulation.experiment",
    "scene_from_scenario": "binsim_loop.simulation.build",
    "simulate": "binsim_loop.simulation.loop",
    "strategy_from_scenario": "binsim_loop.simulation.build",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
