"""One switch, --plant {ideal,realistic}: the presets, the commands that take it, and the
ideal plant giving the walks of before the realistic plant existed (values recorded from
`ddpc walk` at main f68b4c1, before any of this code existed)."""

import json

import pytest

from core.errors import ConfigError
from ddpc.cli import build_parser, main
from sim.plant_names import DEFAULT_PLANT, PLANTS
from sim.plant_presets import (
    IDEAL_CONTROLLER,
    REALISTIC_CONTROLLER,
    controller_for,
    plant_options,
)

# `ddpc walk --duration 4 --json --plant ideal` (nominal gait, default profile, 0.12 m steps),
# recorded at f68b4c1 and re-recorded once, deliberately, when the ZMP preview plan became
# translation invariant (sim.zmp_preview._local): the start plan's CoM no longer carries the
# servo's transient from the standing ZMP's 0.11 m off the origin, which moved these by 1e-8 to
# 5e-7 relative (step_length_mean 0.1198864298209566, cop_offset_mean 0.045971659138902825,
# tracking_error 0.0005005099531171037, max_torque 327.70174480858947 at f68b4c1).
TODAY_NOMINAL_4S = {
    "fell": False, "time_walked": 4.0, "steps": 2, "step_length_mean": 0.1198864869119865,
    "cop_offset_mean": 0.04597226464049773, "tracking_error": 0.0005005102425804036,
    "duration": 4.0, "max_torque": 327.7017426342674,
}


def test_presets_by_name():
    assert PLANTS == ("ideal", "realistic") and DEFAULT_PLANT == "realistic"
    ideal, real = plant_options("ideal"), plant_options("realistic", delay=0.005)
    assert ideal.sensing is None and ideal.name == "ideal"
    assert real.sensing is not None and real.name == "realistic" and real.delay == 0.005
    assert controller_for(ideal) is IDEAL_CONTROLLER
    assert controller_for(real) is REALISTIC_CONTROLLER
    with pytest.raises(ConfigError, match="unknown plant 'stiff'"):
        plant_options("stiff")


@pytest.mark.parametrize("command", ["walk", "collect", "eval tracking", "sim", "console"])
def test_every_command_takes_the_plant_switch_and_defaults_to_realistic(command):
    parser = build_parser()
    args = parser.parse_args(command.split())
    assert args.plant == "realistic"
    assert parser.parse_args([*command.split(), "--plant", "ideal"]).plant == "ideal"


def test_a_bad_plant_name_exits_2_with_the_choices(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["walk", "--plant", "stiff"])
    assert exc.value.code == 2
    assert "invalid choice: 'stiff'" in capsys.readouterr().err


def _walk_json(capsys, *extra):
    assert main(["walk", "--duration", "4", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


REL = 1e-9
"""Relative tolerance on the recorded floats [-]. Not bit for bit: the same code gives last-digit
differences on another CPU (1.1e-10 relative on the tracking error on an AMD EPYC against the
recording machine: BLAS/SIMD kernels dispatch per CPU), while any change to the ideal plant's
code path moves these figures by far more (a changed gain or filter: > 1e-4)."""


def test_the_ideal_plant_gives_todays_walk(capsys):
    out = _walk_json(capsys, "--plant", "ideal")
    assert out["plant"] == "ideal"
    for k, want in TODAY_NOMINAL_4S.items():
        if isinstance(want, float):
            assert out[k] == pytest.approx(want, rel=REL, abs=0.0), k
        else:
            assert out[k] == want, k  # booleans and counts exactly


def test_the_walk_json_says_the_realistic_plant_ran(capsys):
    out = _walk_json(capsys)
    assert out["plant"] == "realistic"
    assert out["fell"] is False and out["time_walked"] == 4.0 and out["steps"] == 2
