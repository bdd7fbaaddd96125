"""platform-sim: the reference simulator for linear-motor stabilized platforms."""

from .params import PAPER, Params

__all__ = ["PAPER", "Params"]
__version__ = "0.1.0"
