"""User profiles: shipped files load, validation errors name the field."""

from __future__ import annotations

import pytest

from core.errors import ConfigError
from sim.profile import Payload, ProfileError, list_profiles, load_profile, profile_from_dict

SHIPPED = ["default", "subject174_payload20", "user163_52kg", "user163_52kg_vest14"]


def test_shipped_profiles():
    assert list_profiles() == sorted(SHIPPED)
    default = load_profile("default")
    assert (default.height, default.mass, default.payloads) == (1.75, 75.0, ())
    assert default.thigh_length == pytest.approx(0.245 * 1.75, abs=1e-4)
    assert default.shank_length == pytest.approx(0.246 * 1.75, abs=1e-4)
    p20 = load_profile("subject174_payload20")
    assert not p20.has_user and p20.payload_mass == 20.0
    assert p20.payloads[0] == Payload("load20", 20.0, "pelvis", (0.05, 0.0, 0.10), 0.15)
    vest = load_profile("user163_52kg_vest14")
    assert vest.mass == 52.0 and vest.payloads[0].body == "torso" and vest.payload_mass == 14.0


def test_load_by_path(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('height = 1.60\nmass = 60\nthigh_length = 0.40\n')
    p = load_profile(path)
    assert (p.name, p.height, p.mass, p.thigh_length) == ("mine", 1.6, 60.0, 0.40)


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"height": 3.1, "mass": 70},
         "profile 'x': height 3.1 m is outside the device's user range 1.5-1.9 m"),
        ({"height": 1.49, "mass": 70}, "height 1.49 m is outside the device's user range"),
        ({"height": 1.91, "mass": 0}, "height 1.91 m is outside the device's user range"),
        ({"height": 1.8, "mass": 90.5},
         "mass 90.5 kg is outside the device's user range 40-90 kg"),
        ({"height": 1.8, "mass": 39}, "mass 39 kg is outside the device's user range 40-90 kg"),
        ({"mass": 70}, "field 'height' is missing"),
        ({"height": 1.7, "mass": 10}, "mass 10 kg is outside the device's user range"),
        ({"height": 1.7, "mass": "heavy"}, "field 'mass' must be a number"),
        ({"height": 1.7, "mass": float("nan")}, "field 'mass' must be finite"),
        ({"height": 1.7, "mass": 70, "thigh_length": 0.9},
         "thigh_length 0.9 m is outside the device's adjustable range 0.36-0.47 m"),
        ({"height": 1.7, "mass": 70, "shank_length": 0.1}, "shank_length 0.1 m is outside"),
        ({"height": 1.7, "mass": 70, "hieght": 1}, "unknown field(s) ['hieght']"),
        ({"height": 1.7, "mass": 70, "payloads": [{"mass": 5, "body": "head"}]},
         "payloads[0]: body 'head' is not one of"),
        ({"height": 1.7, "mass": 70, "payloads": [{"mass": -5, "body": "pelvis"}]},
         "payloads[0]: mass -5 kg is outside 0-60 kg"),
        ({"height": 1.7, "mass": 70, "payloads": [{"mass": 5, "body": "pelvis",
                                                  "offset": [0, 0]}]},
         "payloads[0]: offset must be 3 numbers"),
        ({"height": 1.7, "mass": 70, "payloads": [{"mass": 5, "body": "pelvis",
                                                  "offset": [2, 0, 0]}]},
         "further than 0.5 m from pelvis"),
        ({"height": 1.7, "mass": 70, "payloads": {"mass": 5}}, "payloads must be an array"),
    ],
)
def test_validation_names_the_field(table, needle):
    with pytest.raises(ProfileError) as err:
        profile_from_dict({"name": "x", **table})
    assert needle in str(err.value)
    assert isinstance(err.value, ConfigError)


def test_field_diagnostic():
    with pytest.raises(ProfileError) as err:
        profile_from_dict({"name": "x", "height": 1.2, "mass": 70})
    assert err.value.field == "height" and err.value.value == 1.2
    assert err.value.limits == (1.50, 1.90)


@pytest.mark.parametrize(("height", "mass"), [(1.50, 40.0), (1.90, 90.0), (1.50, 90.0),
                                              (1.90, 40.0), (1.90, 0.0)])
def test_the_whole_user_range_is_accepted(height, mass, tmp_path):
    path = tmp_path / "user.toml"  # written by hand, as the README describes
    path.write_text(f"height = {height}\nmass = {mass}\n")
    p = load_profile(path)
    assert (p.height, p.mass) == (height, mass)
    assert p.thigh_length == round(0.245 * height, 4)


def test_a_profile_outside_the_range_is_refused_by_the_cli(tmp_path, capsys):
    from ddpc.cli import main

    path = tmp_path / "tall.toml"
    path.write_text("height = 1.95\nmass = 80\n")
    assert main(["walk", "--profile", str(path), "--duration", "0.1", "--json"]) == 2
    err = capsys.readouterr().err
    assert "height 1.95 m is outside the device's user range 1.5-1.9 m" in err
    assert "Traceback" not in err


def test_unknown_name_and_bad_toml(tmp_path):
    with pytest.raises(ProfileError, match="unknown profile 'nobody'; shipped: default"):
        load_profile("nobody")
    bad = tmp_path / "bad.toml"
    bad.write_text("height = = 1.7\n")
    with pytest.raises(ProfileError, match="is not valid TOML"):
        load_profile(bad)
    with pytest.raises(ProfileError, match="cannot read profile file"):
        load_profile(tmp_path / "missing.toml")
