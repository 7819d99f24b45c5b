"""The data layer: plain files in the data folder, every write atomic, below the experiments,
the bridge, the console and the command line; above ``core`` and ``sim`` (DESIGN.md, target
layering).

    <data>/collections/<name>/*.npz              collection episodes (store.folder)
    <data>/models/<name>.npz                     G snapshots with hyperparameters and provenance
    <data>/users/<user>/sessions.jsonl           one JSON line per session (store.history)
    <data>/presets/<name>.toml                   a user's preset, current revision (store.presets)
    <data>/presets/revisions/<name>.r<k>.toml    earlier revisions
    <data>/presets/g/<sha256>.npz                the G snapshots presets name, by content hash

Fitting G from episodes is :mod:`store.fitting`, the collect-then-fit pipeline
:mod:`store.pipeline`, names that become file names :mod:`store.names`.
"""
