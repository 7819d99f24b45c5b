"""Per-user records in the data folder: session history and presets (atomic files).

The data layer of DESIGN.md's target layering (above ``core``/``sim``, below ``console`` and
``ddpc``): plain files a clinic can back up and read, every write atomic.

    <data>/users/<user>/sessions.jsonl   one JSON line per session (records.history)
    <data>/presets/<name>.toml           a user's preset, current revision (records.presets)
    <data>/presets/revisions/<name>.r<k>.toml   earlier revisions
    <data>/presets/g/<sha256>.npz        the G snapshots presets name, by content hash
"""
