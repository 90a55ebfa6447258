"""The momentum remap (``spsim.remap.advection.advect_momentum``) conserves momentum and,
with the kinetic energy it returns as heat, total energy: also where a sweep empties a
node (all the matter of its cells leaves, as whole particles do in pic)."""

import numpy as np
import pytest

from spsim.mesh import GHOSTS
from spsim.remap.advection import EMPTIED, advect_momentum

NX, NY = 6, 2
G = GHOSTS
EMPTIED_NODE = G + 3  # along x


def sweep(emptied_mass: float, seed: int = 1):
    """An x sweep of a grid whose node masses are 1 but node ``EMPTIED_NODE``'s (of every
    row), ``emptied_mass``; cell faces EMPTIED_NODE and EMPTIED_NODE + 1 carry a mass 1
    forward, so the dual faces beside that node carry 1/2 in and 1 out: a mass of 1/2
    leaves it empty, all of it to the node after.  No flux reaches the grid's sides."""
    rng = np.random.default_rng(seed)
    shape = (NX + 2 * G + 1, NY + 2 * G + 1)
    mass_flux = np.zeros(shape)
    mass_flux[EMPTIED_NODE : EMPTIED_NODE + 2, :] = 1.0
    node_mass = np.ones(shape)
    node_mass[EMPTIED_NODE, :] = emptied_mass
    xvel, yvel = rng.uniform(-1.0, 1.0, shape), rng.uniform(-1.0, 1.0, shape)
    before = node_mass.copy(), xvel.copy(), yvel.copy()
    node_flux, momentum_x, momentum_y, kinetic_flux, kinetic_loss = (
        np.zeros(shape) for _ in range(5)
    )
    advect_momentum(
        NX, NY, 1, 0, 2, mass_flux, node_mass, xvel, yvel, node_flux, momentum_x, momentum_y,
        kinetic_flux, kinetic_loss, (G, G + NX),
    )  # fmt: skip
    nodes = (slice(G, G + NX + 1), slice(G, G + NY + 1))
    mass_after = node_mass.copy()
    mass_after[G : G + NX + 1] += node_flux[G - 1 : G + NX] - node_flux[G : G + NX + 1]
    fluxes = momentum_x, momentum_y, kinetic_flux
    return before, mass_after, xvel, yvel, kinetic_loss, nodes, fluxes


@pytest.mark.parametrize("emptied_mass", [0.5, 0.5 * (1.0 + 1e-14)], ids=["exactly", "round-off"])
def test_an_emptied_node_gives_its_momentum_and_energy_to_the_node_its_mass_went_to(
    emptied_mass,
):
    (mass, xvel0, yvel0), mass_after, xvel, yvel, kinetic_loss, nodes, _ = sweep(emptied_mass)
    assert np.all(mass_after[EMPTIED_NODE, G : G + NY + 1] <= EMPTIED)
    # at rest, nothing left to heat its (empty) cells
    assert np.all(xvel[EMPTIED_NODE, G : G + NY + 1] == 0.0)
    assert np.all(yvel[EMPTIED_NODE, G : G + NY + 1] == 0.0)
    assert np.all(kinetic_loss[EMPTIED_NODE, G : G + NY + 1] == 0.0)
    # momentum and total energy (kinetic, plus the heat returned to the cells: the
    # specific loss times the node's mass) as before the sweep, to round-off
    for before, after in ((xvel0, xvel), (yvel0, yvel)):
        assert np.sum(mass_after[nodes] * after[nodes]) == pytest.approx(
            np.sum(mass[nodes] * before[nodes]), rel=1e-14, abs=1e-14
        )
    kinetic_before = 0.5 * np.sum(mass[nodes] * (xvel0[nodes] ** 2 + yvel0[nodes] ** 2))
    kinetic_after = 0.5 * np.sum(mass_after[nodes] * (xvel[nodes] ** 2 + yvel[nodes] ** 2))
    heat = np.sum(kinetic_loss[nodes] * mass_after[nodes])
    assert kinetic_after + heat == pytest.approx(kinetic_before, rel=1e-14)


def test_the_emptied_node_and_the_node_after_it_are_remapped_as_one():
    """All the emptied node's mass went to the node after it, so what the two hold after
    the sweep is what they held before plus what the dual faces on their outer sides
    carried (the face between them drops out): the receiver's momentum and its kinetic
    energy plus its heat."""
    before, mass_after, xvel, yvel, kinetic_loss, _, fluxes = sweep(0.5)
    mass, velocities = before[0], before[1:]
    k, r = EMPTIED_NODE, EMPTIED_NODE + 1
    for j in range(G, G + NY + 1):
        for velocity, after, flux in zip(velocities, (xvel, yvel), fluxes, strict=False):
            held = mass[k, j] * velocity[k, j] + mass[r, j] * velocity[r, j]
            expected = held + flux[k - 1, j] - flux[r, j]
            assert mass_after[r, j] * after[r, j] == pytest.approx(expected, rel=1e-14)
        kinetic = [0.5 * mass[n, j] * (velocities[0][n, j] ** 2 + velocities[1][n, j] ** 2)
                   for n in (k, r)]  # fmt: skip
        kinetic_after = 0.5 * mass_after[r, j] * (xvel[r, j] ** 2 + yvel[r, j] ** 2)
        expected = sum(kinetic) + fluxes[2][k - 1, j] - fluxes[2][r, j]
        assert kinetic_after + kinetic_loss[r, j] * mass_after[r, j] == pytest.approx(
            expected, rel=1e-14
        )
