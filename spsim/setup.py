"""Deck -> initial state: regions painted in deck order onto the grid.

Each cell gets the fraction of its volume that every region covers (a later
region overrides earlier ones).  Cells whose centre lies within half a cell
diagonal of some region's boundary are sub-sampled on a uniform
``SUBSAMPLES x SUBSAMPLES`` lattice (in rz each sample weighted by its
radius, so fractions are of volume); the others take the region at their
centre.  A material's volume fraction is the sum over its regions, its
density and energy the volume- and mass-weighted means.  Node velocities are
the regions' momentum over their mass in the node's quarter cells.
"""

from pathlib import Path

import numba
import numpy as np

from spsim.deck import Deck, DeckError
from spsim.mesh import Mesh, build_mesh
from spsim.particles.boxes import one_or_two_boxes
from spsim.particles.pieces import fit_cut
from spsim.remap.advection import node_mass
from spsim.shapes import shape_from_deck
from spsim.state import State

# 20 x 20 samples paint a straight edge at a multiple of 0.05 cell exactly (decimal
# coordinates on a decimal grid: test 1's edges lie 0.6 cell into cells); a curved
# edge misassigns at most the ~3 S samples it crosses.
SUBSAMPLES = 20


def _top_region(shapes, x, y):
    """Index of the last region containing each point (-1: none)."""
    top = np.full(np.shape(x), -1, dtype=np.int64)
    for index, shape in enumerate(shapes):
        top[shape.contains(x, y)] = index
    return top


def _cut_samples(mesh: Mesh, shapes):
    """The cells whose centre lies within half a cell diagonal of a region's boundary,
    their sub-sample points (``SUBSAMPLES``^2 per cell) and the top region at each:
    (cut mask, sample x, sample y, sample region), the samples (ncut, SUBSAMPLES^2)."""
    xc, yc = mesh.cell_centres()
    half_diagonal = 0.5 * np.hypot(mesh.dx, mesh.dy)
    cut = np.zeros(xc.shape, dtype=bool)
    for shape in shapes:
        cut |= np.abs(shape.distance(xc, yc)) <= half_diagonal
    offsets = (np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5
    ox, oy = np.meshgrid(offsets * mesh.dx, offsets * mesh.dy, indexing="ij")
    sx = xc[cut][:, None] + ox.ravel()[None, :]
    sy = yc[cut][:, None] + oy.ravel()[None, :]
    return cut, sx, sy, _top_region(shapes, sx, sy)


def region_fractions(mesh: Mesh, shapes) -> np.ndarray:
    """Volume fraction of every interior cell covered by each region, (nregions, nx, ny)."""
    xc, yc = mesh.cell_centres()
    fractions = np.zeros((len(shapes), mesh.nx, mesh.ny))
    top = _top_region(shapes, xc, yc)
    cut, sx, sy, sample_top = _cut_samples(mesh, shapes)
    for index in range(len(shapes)):
        fractions[index][(top == index) & ~cut] = 1.0
    weight = np.abs(sy) if mesh.rz else np.ones_like(sy)
    weight_sum = weight.sum(axis=1)
    for index in range(len(shapes)):
        fractions[index][cut] = np.sum(weight * (sample_top == index), axis=1) / weight_sum
    return fractions


@numba.njit(cache=True)
def material_pieces(masks, weights, pieces, shares):
    """Each cut cell's material as one box or two: ``masks`` (ncut, S, S) its samples,
    ``weights`` their volume weights; ``pieces`` (ncut, 2, 4) receives sample-index
    boxes (a_low, a_high, b_low, b_high, high exclusive) and ``shares`` (ncut, 2) each
    box's part of the material's volume.  Two boxes where one straight cut splits the
    bounding box into two that the material fills (an L, a re-entrant corner), else the
    bounding box (a second share of 0)."""
    size = masks.shape[1]
    for c in range(masks.shape[0]):
        mask = masks[c]
        count, first, second = one_or_two_boxes(mask, size, size)
        pieces[c, 0, :] = first
        pieces[c, 1, :] = second
        shares[c, 0], shares[c, 1] = 1.0, 0.0
        if count == 2:
            total = 0.0
            part = 0.0
            for a in range(size):
                for b in range(size):
                    if mask[a, b]:
                        total += weights[c, a, b]
                        if first[0] <= a < first[1] and first[2] <= b < first[3]:
                            part += weights[c, a, b]
            shares[c, 0], shares[c, 1] = part / total, 1.0 - part / total


@numba.njit(cache=True)
def material_cuts(masks, weights, pieces, shares, y_low, step_y, radial, cuts):
    """The line cutting each cut cell's material box where the material does not fill
    it (a slanted or curved interface): ``cuts`` (ncut, 3) receives (cut_s, cut_t,
    cut_d) in the box's unit coordinates (``spsim.particles.pieces``), by moment of
    fluid: the line whose piece holds the material's sampled part of the box's volume
    (``weights``) with the centroid of its samples; (0, 0, 0) where the material fills
    its box (or its two boxes: ``shares``' second part, ``material_pieces``).
    ``y_low``: each cell's lower y side, ``step_y`` the samples' spacing in y."""
    for c in range(masks.shape[0]):
        cuts[c, :] = 0.0
        a_low, a_high, b_low, b_high = pieces[c, 0]
        if shares[c, 1] > 0.0 or a_high <= a_low:
            continue  # an L of two full boxes, or no material
        inside = 0.0
        total = 0.0
        count = 0
        centroid_s = 0.0
        centroid_t = 0.0
        for a in range(a_low, a_high):
            for b in range(b_low, b_high):
                total += weights[c, a, b]
                if masks[c, a, b]:
                    inside += weights[c, a, b]
                    count += 1
                    centroid_s += (a - a_low + 0.5) / (a_high - a_low)
                    centroid_t += (b - b_low + 0.5) / (b_high - b_low)
        if count == (a_high - a_low) * (b_high - b_low):
            continue  # the material fills its box
        low = y_low[c] + step_y * b_low
        height = step_y * (b_high - b_low)
        cuts[c, 0], cuts[c, 1], cuts[c, 2] = fit_cut(
            inside / total, centroid_s / count, centroid_t / count, low, height, radial
        )


def material_boxes(mesh: Mesh, regions, material_names):
    """The boxes of every interior cell each material occupies, for the initial
    particles (``spsim.particles.seeding``): the cell, or in a cell a region's boundary
    cuts, the bounding box of the material's sub-samples, or two boxes where the
    material is an L (``material_pieces``), and the line that cuts a box the material
    does not fill (``material_cuts``).  Returns boxes (nmat, 2, 4, nx, ny) as
    x_low, x_high, y_low, y_high, each box's part of the material's volume
    (nmat, 2, nx, ny), the second 0 where there is one box, and the boxes' lines
    (nmat, 2, 3, nx, ny) as cut_s, cut_t, cut_d (0 for a whole box)."""
    shapes = [shape_from_deck(region.shape) for region in regions]
    cut, sx, sy, sample_top = _cut_samples(mesh, shapes)
    nmat = len(material_names)
    boxes = np.empty((nmat, 2, 4, mesh.nx, mesh.ny))
    boxes[:, :, 0] = mesh.x_nodes[:-1, None]
    boxes[:, :, 1] = mesh.x_nodes[1:, None]
    boxes[:, :, 2] = mesh.y_nodes[None, :-1]
    boxes[:, :, 3] = mesh.y_nodes[None, 1:]
    shares = np.zeros((nmat, 2, mesh.nx, mesh.ny))
    shares[:, 0] = 1.0
    cuts = np.zeros((nmat, 2, 3, mesh.nx, mesh.ny))
    region_material = np.array([material_names.index(region.material) for region in regions])
    weights = (np.abs(sy) if mesh.rz else np.ones_like(sy)).reshape(-1, SUBSAMPLES, SUBSAMPLES)
    x_low, y_low = np.meshgrid(mesh.x_nodes[:-1], mesh.y_nodes[:-1], indexing="ij")
    step_x, step_y = mesh.dx / SUBSAMPLES, mesh.dy / SUBSAMPLES
    for m in range(nmat):
        inside = (sample_top >= 0) & (region_material[np.maximum(sample_top, 0)] == m)
        masks = inside.reshape(-1, SUBSAMPLES, SUBSAMPLES)
        pieces = np.zeros((masks.shape[0], 2, 4), dtype=np.int64)
        part = np.zeros((masks.shape[0], 2))
        material_pieces(masks, weights, pieces, part)
        lines = np.zeros((masks.shape[0], 3))
        material_cuts(masks, weights, pieces, part, y_low[cut], step_y, mesh.rz, lines)
        some = inside.any(axis=1)
        for column in range(3):
            cuts[m, 0, column][cut] = lines[:, column]
        for k in range(2):
            for side, (origin, step, column) in enumerate(
                ((x_low, step_x, 0), (x_low, step_x, 1), (y_low, step_y, 2), (y_low, step_y, 3))
            ):  # fmt: skip
                edge = origin[cut] + step * pieces[:, k, column]
                boxes[m, k, side][cut] = np.where(some, edge, boxes[m, k, side][cut])
            shares[m, k][cut] = np.where(some, part[:, k], shares[m, k][cut])
    return boxes, shares, cuts


def _region_velocity(region, xn, yn):
    """The velocity field (u, v) a region prescribes, evaluated at the points (xn, yn)."""
    if region.u_radial is None:
        return np.full(xn.shape, region.u[0]), np.full(xn.shape, region.u[1])
    rx, ry = xn - region.center[0], yn - region.center[1]
    radius = np.hypot(rx, ry)
    scale = np.divide(region.u_radial, radius, out=np.zeros_like(radius), where=radius > 0)
    return scale * rx, scale * ry


def node_velocity(mesh: Mesh, regions, shapes, fractions) -> tuple[np.ndarray, np.ndarray]:
    """Velocity components at the interior and boundary nodes: the momentum of the
    regions' matter in the node's four quarter cells over its mass, each region's
    velocity field taken at the node.  A node with no matter around it takes the
    velocity of the region at the node.

    The node carries a quarter of each surrounding cell's mass (the nodal mass of
    the Lagrangian step), so a node beside a region's edge moves with the matter
    it carries: a free surface's outer nodes move with the surface, where the
    region at the node (the vacuum) would hold them at rest and stretch its cells.
    """
    xn, yn = np.meshgrid(mesh.x_nodes, mesh.y_nodes, indexing="ij")
    density = np.zeros(mesh.shape)  # one region's, the ghosts empty
    nodal = np.zeros(mesh.shape)
    mass = np.zeros(xn.shape)
    momentum_x = np.zeros(xn.shape)
    momentum_y = np.zeros(xn.shape)
    velocities = [_region_velocity(region, xn, yn) for region in regions]
    for index, (region, (u, v)) in enumerate(zip(regions, velocities, strict=True)):
        density[mesh.interior] = fractions[index] * region.rho
        node_mass(density, mesh.volume, nodal)
        region_mass = nodal[mesh.nodes]
        mass += region_mass
        momentum_x += region_mass * u
        momentum_y += region_mass * v
    top = _top_region(shapes, xn, yn)
    u = np.zeros(xn.shape)
    v = np.zeros(xn.shape)
    for index, (region_u, region_v) in enumerate(velocities):
        here = (top == index) & (mass <= 0.0)
        u[here], v[here] = region_u[here], region_v[here]
    moving = mass > 0.0
    u[moving] = momentum_x[moving] / mass[moving]
    v[moving] = momentum_y[moving] / mass[moving]
    return u, v


def region_energy(region, eos) -> float:
    """Specific internal energy of a region: given, or from its pressure (vacuum: 0)."""
    if region.e is not None:
        return region.e
    if region.p is None:
        return 0.0
    return eos.energy_from_pressure(region.rho, region.p)


class BadPainting(ValueError):
    """The deck's regions do not paint the grid as a run needs."""

    def deck_error(self, deck_path: Path) -> DeckError:
        """This, as the deck at ``deck_path``'s problems, one a line."""
        return DeckError([f"{Path(deck_path).name}: {line}" for line in str(self).split("\n")])


class UncoveredCells(BadPainting):
    """Some cells are not (fully) covered by any region."""


class EmptyRegions(BadPainting):
    """Some regions paint no volume anywhere on the grid."""


# what a region paints (``region_paints``): some volume; none, the regions after it
# covering all its shape does; none, its shape covering no centre or sample of a cell
PAINTS, OVERRIDDEN, MISSES_THE_CELLS = 2, 1, 0


def check_covered(mesh: Mesh, fractions: np.ndarray, first_cell=(0, 0)) -> None:
    """Raise ``UncoveredCells`` unless the regions' ``fractions`` (``region_fractions``)
    cover every cell wholly.  ``first_cell``: the index of the mesh's first cell in the
    whole grid (a block's, for the messages); ``UncoveredCells.cell`` is the first
    uncovered one in that index."""
    covered = fractions.sum(axis=0)
    if np.any(covered < 1.0 - 1e-12):
        i, j = np.argwhere(covered < 1.0 - 1e-12)[0]
        xc, yc = mesh.cell_centres()
        cell = (int(i) + first_cell[0], int(j) + first_cell[1])
        error = UncoveredCells(
            f"region: cell ({cell[0]}, {cell[1]}) at ({xc[i, j]:.6g}, {yc[i, j]:.6g}) is "
            f"{100 * (1 - covered[i, j]):.3g}% outside every region; add an "
            '"everywhere" region first'
        )
        error.cell = cell
        raise error


def region_paints(mesh: Mesh, shapes, fractions: np.ndarray) -> np.ndarray:
    """What each region paints of ``mesh``'s cells, given their ``fractions``
    (``region_fractions``): ``PAINTS``, ``OVERRIDDEN`` or ``MISSES_THE_CELLS``. Over
    blocks of a grid the whole grid's is the largest of the blocks'."""
    paints = np.where(fractions.reshape(len(shapes), -1).max(axis=1, initial=0.0) > 0.0,
                      PAINTS, MISSES_THE_CELLS)  # fmt: skip
    for index in np.flatnonzero(paints != PAINTS):
        if region_fractions(mesh, [shapes[index]]).max(initial=0.0) > 0.0:
            paints[index] = OVERRIDDEN
    return paints


def check_regions_paint(mesh: Mesh, regions, paints) -> None:
    """Raise ``EmptyRegions`` naming every region that paints no volume on the whole grid
    (``paints``: ``region_paints`` of it) and why: its material would be missing from
    the run without a word."""
    problems = []
    for index in np.flatnonzero(np.asarray(paints) != PAINTS):
        region = regions[index]
        where = f"region[{index}] (material {region.material}, shape {region.shape.kind})"
        if paints[index] == OVERRIDDEN:
            why = "the regions after it paint over all it covers; remove or reorder them"
        else:
            why = (
                f"it holds no cell's centre and none of the {SUBSAMPLES} x {SUBSAMPLES} "
                f"points a cell it cuts is sampled at ({mesh.dx / SUBSAMPLES:.3g} x "
                f"{mesh.dy / SUBSAMPLES:.3g} apart): it is too small for mesh.cells (or "
                "too little of it lies in the mesh); enlarge it or refine the mesh"
            )
        problems.append(f"{where} paints no volume on the grid: {why}")
    if problems:
        raise EmptyRegions("\n".join(problems))


def check_deck_painting(deck: Deck) -> None:
    """``check_covered`` and ``check_regions_paint`` of the deck's regions on its whole
    grid, without building the state (``spsim validate``: what a run of the deck checks
    first)."""
    mesh = build_mesh(deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells)
    shapes = [shape_from_deck(r.shape) for r in deck.region]
    fractions = region_fractions(mesh, shapes)
    check_covered(mesh, fractions)
    check_regions_paint(mesh, deck.region, region_paints(mesh, shapes, fractions))


def initial_state(mesh: Mesh, regions, material_names, eos_list) -> State:
    """State at t = 0 of the whole grid ``mesh`` (``painted_state``); ``BadPainting``
    if the regions leave some of a cell uncovered or some region paints nothing."""
    state, paints = painted_state(mesh, regions, material_names, eos_list)
    check_regions_paint(mesh, regions, paints)
    return state


def painted_state(
    mesh: Mesh, regions, material_names, eos_list, first_cell=(0, 0)
) -> tuple[State, np.ndarray]:
    """State at t = 0: per-material fractions, densities and energies, node velocities;
    and what each region paints of these cells (``region_paints``).
    ``UncoveredCells`` (``check_covered``, ``first_cell`` its) if the regions leave some
    of a cell uncovered."""
    shapes = [shape_from_deck(region.shape) for region in regions]
    fractions = region_fractions(mesh, shapes)
    check_covered(mesh, fractions, first_cell)
    state = State.zeros(len(material_names), mesh.shape)
    cells = mesh.interior
    for m, name in enumerate(material_names):
        mine = [k for k, region in enumerate(regions) if region.material == name]
        beta = sum((fractions[k] for k in mine), np.zeros(fractions.shape[1:]))
        mass = sum((fractions[k] * regions[k].rho for k in mine), np.zeros_like(beta))
        internal = sum(
            (fractions[k] * regions[k].rho * region_energy(regions[k], eos_list[m]) for k in mine),
            np.zeros_like(beta),
        )
        state.fraction[m][cells] = beta
        state.mat_density0[m][cells] = np.divide(
            mass, beta, out=np.zeros_like(beta), where=beta > 0
        )
        state.mat_energy0[m][cells] = np.divide(
            internal, mass, out=np.zeros_like(mass), where=mass > 0
        )
    u, v = node_velocity(mesh, regions, shapes, fractions)
    state.xvel0[mesh.nodes] = u
    state.yvel0[mesh.nodes] = v
    return state, region_paints(mesh, shapes, fractions)
