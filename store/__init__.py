"""The data layer: the data folder (collection episodes, G snapshots with their
hyperparameters and provenance, atomic files), fitting G from episodes, and the
collect-then-fit pipeline. Below the experiments, the bridge, the console and the command
line; above ``core`` and ``sim`` (DESIGN.md, target layering)."""
