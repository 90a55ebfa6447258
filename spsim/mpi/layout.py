"""How the grid's interior cells split into ``px x py`` blocks, one per MPI rank."""

from spsim.mesh import GHOSTS


def split(cells: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` consecutive ranges of ``cells`` cells as (first, count), the larger first."""
    base, extra = divmod(cells, parts)
    ranges, first = [], 0
    for k in range(parts):
        count = base + (1 if k < extra else 0)
        ranges.append((first, count))
        first += count
    return ranges


def layout_problem(ranks: int, cells, layout) -> str | None:
    """Why ``layout`` = (px, py) does not fit ``ranks`` ranks on ``cells`` = (nx, ny)."""
    px, py = layout
    nx, ny = cells
    if px * py != ranks:
        return f"run.ranks = [{px}, {py}]: {px * py} blocks for {ranks} MPI ranks"
    if nx // px < GHOSTS or ny // py < GHOSTS:
        return (
            f"run.ranks = [{px}, {py}]: blocks of {nx // px} x {ny // py} cells of the "
            f"{nx} x {ny} grid; every block needs at least {GHOSTS} x {GHOSTS} (the ghost layers)"
        )
    return None


def choose_layout(ranks: int, cells) -> tuple[int, int] | None:
    """The (px, py) with px * py = ranks whose blocks have the shortest boundaries between
    them, (px - 1) ny + (py - 1) nx (the halo), and at least ``GHOSTS`` cells each way;
    of equal ones the one with more columns: fields are stored with j (y) the fastest
    index, so the layers a block swaps with its x neighbours are whole rows, one run of
    memory each, and those of its y neighbours are short pieces of every row (CloverLeaf's
    problem, egak at 512^2 on 2 ranks: 2 x 1 blocks 3 % faster than 1 x 2).  None if no
    layout fits."""
    nx, ny = cells
    fits = [
        ((px - 1) * ny + (ranks // px - 1) * nx, -px)
        for px in range(1, ranks + 1)
        if ranks % px == 0 and layout_problem(ranks, cells, (px, ranks // px)) is None
    ]
    if not fits:
        return None
    px = -min(fits)[1]
    return px, ranks // px
