"""The initial operating point of a model with gensets.

The inverter DGs hold their buses at their references under their laws, as without a genset
(:func:`mgsim.engine.rest_point.equilibrium_system`). A genset has no law: its bus is held at
its own references ``V*, delta*`` (the secondary's, at ``t = 0``) and the voltage that drives
its stator branch is an unknown of the equilibrium (where an inverter's would be its law's
output). From that network solution each machine is initialized backwards
(:meth:`mgsim.physics.network_genset.NetworkGenset.steady`): its rotor from the terminal
voltage and stator current, the governor's and exciter's states and the references that
hold it there, so every rate is zero and a run with no event stays put to round-off. At rest
the sub-transient voltage equals the branch voltage solved for (tests/test_genset_plant.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.genset_field import GensetField
from mgsim.engine.rest_point import equilibrium_system, solve_scaled
from mgsim.model.gensets import GensetRotors
from mgsim.physics.errors import SteadyStateError

Array = NDArray[np.float64]


def genset_operating_point(model: Model) -> Array:
    """The closed-loop state ``[x; z]`` [SI] at rest at sample 0 (module docstring).

    Raises
    ------
    SteadyStateError
        If the network's equilibrium is singular.
    """
    rotors = model.plant.gensets
    assert rotors is not None
    lhs, rhs, sc = equilibrium_system(model, 0)
    lay, n, nx, nz = model.plant.layout, model.plant.n, model.plant.nx, model.law.nz
    ref = model.references(np.array([0]))[0]
    for idx in rotors.indices(lay):  # solved afterwards, in closed form
        lhs[idx] = 0.0
        lhs[idx, idx] = 1.0
        rhs[idx] = 0.0
    buses = model.plant.topology.bus_ids
    for k in rotors.at:  # the bus at its references instead of u = D y + D_z z
        for axis, name in enumerate(("v_od", "v_oq")):
            row = nx + nz + axis * n + int(k)
            lhs[row] = 0.0
            lhs[row, lay.index(name, buses[k])] = 1.0
            rhs[row] = ref[axis * n + int(k)]
    try:
        X = solve_scaled(lhs, rhs, sc)[: nx + nz]
    except ArithmeticError:
        raise SteadyStateError(
            "the network with its gensets has no unique operating point"
        ) from None
    return with_machines_at_rest(model, rotors, X)


def with_machines_at_rest(model: Model, rotors: GensetRotors, X: Array) -> Array:
    """``X`` [SI] with each genset's states at rest for its terminal conditions there."""
    out = X.copy()
    field = GensetField(model)
    for g, (unit, idx) in enumerate(zip(rotors.units, rotors.indices(model.plant.layout),
                                        strict=True)):  # fmt: skip
        out[idx] = unit.steady(*field.terminal(X, g))
    return out
