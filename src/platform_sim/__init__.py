"""platform-sim: the reference simulator for linear-motor stabilized platforms."""

from .params import PAPER, Params
from . import rig_effects  # noqa: F401  (registers the §7b effects into effects.REGISTRY)

__all__ = ["PAPER", "Params"]
__version__ = "0.1.0"
