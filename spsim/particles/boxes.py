"""A material's part of a cell as one box or two, from a boolean mask on a lattice
of the cell (its sub-samples at t = 0, ``spsim.setup``; the sub-rectangles between
its pieces' edges in the combination, ``spsim.particles.combine``).  Boxes are index
ranges (a_low, a_high, b_low, b_high), high exclusive."""

import numba


@numba.njit(cache=True)
def mask_full(mask, a0, a1, b0, b1):
    """Whether every entry of mask[a0:a1, b0:b1] is set (an empty range is not)."""
    if a1 <= a0 or b1 <= b0:
        return False
    for a in range(a0, a1):
        for b in range(b0, b1):
            if not mask[a, b]:
                return False
    return True


@numba.njit(cache=True)
def mask_bounds(mask, a0, a1, b0, b1):
    """The bounding box of the set entries of mask[a0:a1, b0:b1]; (0, 0, 0, 0) for none."""
    lo_a, hi_a, lo_b, hi_b = a1, a0, b1, b0
    for a in range(a0, a1):
        for b in range(b0, b1):
            if mask[a, b]:
                lo_a, hi_a = min(lo_a, a), max(hi_a, a + 1)
                lo_b, hi_b = min(lo_b, b), max(hi_b, b + 1)
    if hi_a <= lo_a:
        return 0, 0, 0, 0
    return lo_a, hi_a, lo_b, hi_b


@numba.njit(cache=True)
def one_or_two_boxes(mask, n_a, n_b):
    """The set entries of mask[:n_a, :n_b] as boxes: (1, box, box) where they fill their
    bounding box; (2, first, second) where one straight cut splits that into two boxes
    they fill (an L, a re-entrant corner); else (0, bounding box, bounding box)."""
    box = mask_bounds(mask, 0, n_a, 0, n_b)
    a0, a1, b0, b1 = box
    if mask_full(mask, a0, a1, b0, b1):
        return 1, box, box
    for axis in range(2):
        start, stop = (a0, a1) if axis == 0 else (b0, b1)
        for cut in range(start + 1, stop):
            if axis == 0:
                first = mask_bounds(mask, a0, cut, b0, b1)
                second = mask_bounds(mask, cut, a1, b0, b1)
            else:
                first = mask_bounds(mask, a0, a1, b0, cut)
                second = mask_bounds(mask, a0, a1, cut, b1)
            if mask_full(mask, first[0], first[1], first[2], first[3]) and mask_full(
                mask, second[0], second[1], second[2], second[3]
            ):
                return 2, first, second
    return 0, box, box
