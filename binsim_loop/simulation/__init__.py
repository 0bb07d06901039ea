"""Simulations: a scenario's scene, the closed loop, run records, batches, statistics, figures.

- `scene`: from a checked scenario to the pieces of a simulation (the edge that opens files);
- `loop`: plan, move, listen, update, in audio or model mode;
- `batch`: seeded runs on local processes or Dask, saved and resumed;
- `stats`: statistics over runs;
- `figures`: the runs and tables behind the paper's figures.
"""
