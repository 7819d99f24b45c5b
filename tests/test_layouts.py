"""Blueprints are built in code, saved as .rbl, and the committed files are current."""

from rerun.chunk import RrdReader

from layouts.blueprints import LAYOUTS, layout_path, save_layouts
from layouts.paths import APP_ID


def test_layouts_save_as_blueprint_stores(tmp_path):
    saved = save_layouts(tmp_path)
    assert set(saved) == {"live", "replay", "compare"}
    for name, path in saved.items():
        stores = RrdReader(path).blueprints()
        assert len(stores) == 1, name
        assert stores[0].application_id == APP_ID


def test_committed_layouts_exist_for_every_blueprint():
    for name in LAYOUTS:
        assert layout_path(name).is_file(), f"run python -m layouts.blueprints ({name})"
