"""The names of the plants a run can walk on (no imports: the command line reads them)."""

PLANTS = ("ideal", "realistic")
"""``ideal``: the controller reads the simulator's state; ``realistic``: it reads the device's
sensors through its state estimator (see :mod:`sim.plant_presets`) [-]."""
DEFAULT_PLANT = "realistic"
"""The plant every command walks on unless told otherwise [-]."""

PLANT_HELP = ("plant: realistic (sensors with their latencies, state estimator, gains tuned "
              "for them; the default) or ideal (the controller reads the simulator's state)")
"""Help text of ``--plant``."""


def add_plant_argument(parser) -> None:
    """Adds ``--plant {ideal,realistic}`` (default realistic) to an argparse parser."""
    parser.add_argument("--plant", choices=PLANTS, default=DEFAULT_PLANT, help=PLANT_HELP)
