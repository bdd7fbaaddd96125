"""The spatial platform (docs/conventions.md §10): three planar legs around the column.

Modules, in the order the data flows: :mod:`.params` (the parameters), :mod:`.rotations`
(orientation conventions), :mod:`.kinematics` (inverse and forward kinematics, the
actuator Jacobian), :mod:`.mjcf` (the MuJoCo model), :mod:`.simulation` (the MuJoCo
runner), :mod:`.analytic` (the analytic model), :mod:`.experiments` (the standard
experiments on both), :mod:`.validation` and :mod:`.report` (``validate --model spatial``).
"""

from .params import SPATIAL, SpatialParams

__all__ = ["SPATIAL", "SpatialParams"]
