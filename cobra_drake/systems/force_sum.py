"""Sums lists of applied spatial forces: the plant has a single applied-force input."""

from __future__ import annotations

from pydrake.common.cpp_param import List
from pydrake.common.value import Value
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem

ForceList = List[ExternallyAppliedSpatialForce_[float]]


class ForceListSum(LeafSystem):
    """Concatenates `n` lists of ExternallyAppliedSpatialForce (inputs `forces_0`, ...;
    unconnected ones count as empty) into `spatial_forces`: the plant has a single
    applied-force input."""

    def __init__(self, n: int):
        super().__init__()
        self._inputs = [
            self.DeclareAbstractInputPort(f"forces_{i}", Value[ForceList]()) for i in range(n)
        ]
        self.DeclareAbstractOutputPort("spatial_forces", lambda: Value[ForceList](), self._calc)

    def _calc(self, context, output):
        forces = []
        for port in self._inputs:
            if port.HasValue(context):
                forces.extend(port.Eval(context))
        output.set_value(forces)
