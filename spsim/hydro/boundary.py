"""Ghost layers from the boundary conditions of the four sides.

Sides are numbered ``XMIN, XMAX, YMIN, YMAX``.  Each field gets, per side, a
fill mode and a value; ``Boundaries`` maps the deck's boundary kinds (wall,
outflow, inflow, pressure) to these modes for every field.
"""

import numba
import numpy as np

from spsim.mesh import GHOSTS

XMIN, XMAX, YMIN, YMAX = 0, 1, 2, 3
ALL_SIDES = np.ones(4, dtype=np.bool_)  # a serial grid's sides are all physical

# Cell-field fill modes.
MIRROR, COPY, FIXED = 0, 1, 2
# Node-field fill modes (COPY and FIXED as above; FIXED also sets the boundary node).
ODD, EVEN = 3, 4


@numba.njit(cache=True)
def _fill_side(field, start, far, step, mode, value, along_x, node):
    """Fill the ghosts outside one side.

    ``start`` is the outermost interior cell (cell fields) or the boundary node
    (node fields), ``far`` the one at the opposite side, and ``step`` (+1 or
    -1) points out of the domain.  Cells mirror about the face, nodes about the
    boundary node; a grid thinner than the ghost layers mirrors its far end.
    """
    span = field.shape[1] if along_x else field.shape[0]
    for k in range(1, GHOSTS + 1):
        ghost = start + step * k
        if mode == COPY:
            source = start
        elif node:
            source = start - step * k
        else:
            source = start - step * (k - 1)
        if (source - far) * step < 0:
            source = far
        for t in range(span):
            gi, gj, si, sj = (ghost, t, source, t) if along_x else (t, ghost, t, source)
            if mode == FIXED:
                field[gi, gj] = value
            elif mode == ODD:
                field[gi, gj] = -field[si, sj]
            else:
                field[gi, gj] = field[si, sj]
    if node and mode in (FIXED, ODD):
        boundary_value = value if mode == FIXED else 0.0
        for t in range(span):
            if along_x:
                field[start, t] = boundary_value
            else:
                field[t, start] = boundary_value


@numba.njit(cache=True)
def _side_span(side, nx, ny, node):
    """``_fill_side``'s start, far and step for a side of a cell field (``node=False``)
    or a node field, and whether it is an x side."""
    x_side = side < YMIN
    last = GHOSTS + (nx if x_side else ny) - 1 + node
    if side in (XMIN, YMIN):
        return GHOSTS, last, -1, x_side
    return last, GHOSTS, 1, x_side


@numba.njit(cache=True)
def fill_ghosts(stack, nx, ny, node, modes, values, physical, first_side, last_side):
    """Fill the ghost layers of every field of ``stack`` (one per material, or one) of cell
    fields (``node=False``) or node fields, outside the ``physical`` sides among
    ``first_side .. last_side`` (all four in serial; an MPI block fills its x sides, has
    its neighbours', then its y sides).  ``values[m]``: field m's value per side.

    The x sides are filled first over every row, then the y sides over every
    column, so the corners take the y sides' values.  (The sides are run-time
    values: one compiled ``_fill_side`` serves every side and field.)
    """
    for m in range(stack.shape[0]):
        field = stack[m]
        for side in range(first_side, last_side + 1):
            if physical[side]:
                start, far, step, x_side = _side_span(side, nx, ny, node)
                _fill_side(field, start, far, step, modes[side], values[m, side], x_side, node)


@numba.njit(cache=True)
def fill_flux_ghosts(flux, nx, ny, di, modes, physical):
    """Fill a sweep's face flux outside the domain as the images of the interior's, the
    way the boundaries fill the cells there (``modes``: the cell modes of the sides), on
    the ``physical`` sides (all four in serial; an MPI block's others are exchanged).

    Along the sweep the flux is face-centred, so it mirrors about the boundary face,
    odd at a wall (the wall's own flux is zero) and copied at an open side; beside the
    sweep it mirrors or copies like the cells.  FIXED (inflow) sides keep the fluxes
    of their fixed ghost state.
    """
    for k in range(4):  # the two sides across the sweep first, then the two beside it
        side = k if di == 1 else (k + 2) % 4
        if not physical[side] or modes[side] == FIXED:
            continue
        across = k < 2  # face-centred there, like a node field
        start, far, step, x_side = _side_span(side, nx, ny, across)
        mode = modes[side]
        if across:
            mode = ODD if mode == MIRROR else COPY
        _fill_side(flux, start, far, step, mode, 0.0, x_side, across)


CELL_FIELDS = ("density", "energy", "pressure", "soundspeed", "viscosity")
MATERIAL_FIELDS = ("fraction", "mat_density", "mat_energy")
NODE_FIELDS = ("xvel", "yvel")
SIDES = ("xmin", "xmax", "ymin", "ymax")


class Boundaries:
    """Per-field ghost fill modes of the deck's ``[boundary]`` table.

    ``wall``: reflecting (cells mirror, normal velocity odd, tangential even);
    ``outflow``: zero gradient; ``inflow``: a prescribed state of one material
    (beta = 1, rho, e, u) in the ghosts and on the boundary nodes;
    ``pressure``: a prescribed pressure (and no viscosity) in the ghosts,
    other fields zero-gradient.  Material fields have a value per material.
    """

    def __init__(self, deck_boundary, nmat: int, inflow_state):
        """``inflow_state(side_model) -> (material index, rho, e, p, c)`` evaluates an inflow."""
        names = CELL_FIELDS + MATERIAL_FIELDS + NODE_FIELDS
        self.modes = {name: np.zeros(4, np.int64) for name in names}
        self.values = {name: np.zeros((nmat, 4)) for name in names}
        for side, side_name in enumerate(SIDES):
            model = getattr(deck_boundary, side_name)
            normal, tangential = ("xvel", "yvel") if side in (XMIN, XMAX) else ("yvel", "xvel")
            if model.kind == "wall":
                self._set(side, CELL_FIELDS + MATERIAL_FIELDS, MIRROR)
                self._set(side, (normal,), ODD)
                self._set(side, (tangential,), EVEN)
            elif model.kind == "outflow":
                self._set(side, names, COPY)
            elif model.kind == "inflow":
                material, rho, e, p, c = inflow_state(model)
                state = {"density": rho, "energy": e, "pressure": p, "soundspeed": c,
                         "viscosity": 0.0, "xvel": model.u[0], "yvel": model.u[1]}  # fmt: skip
                for name, value in state.items():
                    self._set(side, (name,), FIXED, value)
                self._set(side, MATERIAL_FIELDS, FIXED, 0.0)
                for name, value in zip(MATERIAL_FIELDS, (1.0, rho, e), strict=True):
                    self.values[name][material, side] = value
            elif model.kind == "pressure":
                self._set(side, names, COPY)
                self._set(side, ("pressure",), FIXED, model.p)
                self._set(side, ("viscosity",), FIXED, 0.0)
            else:
                raise ValueError(f"boundary kind {model.kind!r} has no ghost fill")

    def _set(self, side, names, mode, value=0.0):
        for name in names:
            self.modes[name][side] = mode
            self.values[name][:, side] = value

    def fill_flux(self, flux, nx, ny, di):
        """A sweep's face fluxes outside the domain as the interior's boundary images
        (``fill_flux_ghosts``); (di, 1 - di) is the sweep's direction."""
        fill_flux_ghosts(flux, nx, ny, di, self.modes["density"], ALL_SIDES)

    def fill(self, name, field, nx, ny, physical=ALL_SIDES, sides=(XMIN, YMAX)):
        """Fill the ghosts of the field called ``name`` (material fields: every material)
        outside the ``physical`` sides among ``sides`` (first and last: ``fill_ghosts``)."""
        stack = field.reshape(-1, *field.shape[-2:])
        node = name in NODE_FIELDS
        fill_ghosts(stack, nx, ny, node, self.modes[name], self.values[name], physical, *sides)
