"""Pydantic models of a deck: the contract between the TOML input and the solver.

Attribute names are the TOML key names; docs/decks.md documents them (written from these
models by scripts/deck_reference.py: rerun it after a change here).
Units are any consistent set: the code is unit-free (the paper's decks use g/cm^3, cm
and 10 us). Checks that involve one field are field constraints; checks that involve
several fields are each model's `_problems`, reported at the offending key.
"""

import math
import unicodedata
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

Location = tuple[str | int, ...]
Problem = tuple[Location, str]  # (key path relative to the model, reason)


def _increasing(pair: tuple[float, float]) -> tuple[float, float]:
    if pair[1] <= pair[0]:
        raise ValueError("must be [low, high] with low < high")
    return pair


def _non_zero(vector: tuple[float, float]) -> tuple[float, float]:
    if vector == (0.0, 0.0):
        raise ValueError("must not be the zero vector")
    return vector


def _usable_name(name: str) -> str:
    """A material name that can name HDF5 datasets and XDMF attributes (density_<name>)."""
    if "/" in name:
        raise ValueError("must not contain '/' (it names HDF5 datasets such as density_<name>)")
    if any(unicodedata.category(char).startswith("C") for char in name):
        raise ValueError("must not contain control or unprintable characters")
    if name != name.strip():
        raise ValueError("must not begin or end with white space")
    return name


def _perfect_square(count: int) -> int:
    if math.isqrt(count) ** 2 != count:
        raise ValueError("must be a perfect square (1, 4, 9, 16, ...)")
    return count


Vector = tuple[float, float]
Interval = Annotated[tuple[float, float], AfterValidator(_increasing)]
NonZeroVector = Annotated[tuple[float, float], AfterValidator(_non_zero)]
CellCount = Annotated[int, Field(ge=1)]
PerfectSquare = Annotated[int, Field(ge=1, le=2**31 - 1), AfterValidator(_perfect_square)]


class _Model(BaseModel):
    """Base of every deck model: unknown keys and non-finite numbers are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    def _problems(self) -> list[Problem]:
        """Cross-field problems of this model; models with such rules override this."""
        return []

    @model_validator(mode="after")
    def _check_cross_fields(self) -> "_Model":
        problems = self._problems()
        if problems:
            raise ValidationError.from_exception_data(
                type(self).__name__,
                [
                    InitErrorDetails(
                        type=PydanticCustomError("deck_rule", "{reason}", {"reason": reason}),
                        loc=loc,
                        input=None,
                    )
                    for loc, reason in problems
                ],
            )
        return self


# The smallest time step a run takes, as a part of run.t_end: a smaller one is a collapse.
SMALLEST_DT = 1e-12


class Run(_Model):
    """What to run and for how long. Times are in the deck's time unit."""

    title: str = Field("", description="Free text shown in outputs and logs.")
    method: Literal["egak", "pic", "sp"] = Field(
        "egak",
        description=(
            "How material moves between cells: 'egak' (volume fractions on the grid), "
            "'pic' (whole particles) or 'sp' (split particles)."
        ),
    )
    t_end: float = Field(gt=0, description="Simulation time at which the run stops (> 0).")
    cfl: float = Field(0.5, gt=0, le=1, description="Sound-speed Courant number, 0 < cfl <= 1.")
    dt_initial: float | None = Field(
        None,
        gt=0,
        description="First time step (>= 1e-12 t_end); absent = the CFL-limited dt times 0.1.",
    )
    dt_max: float | None = Field(
        None, gt=0, description="Largest allowed time step (>= 1e-12 t_end); absent = no limit."
    )
    dt_growth: float = Field(
        1.5, gt=1, description="Largest allowed ratio dt(n+1)/dt(n) between steps (> 1)."
    )
    max_cycles: int | None = Field(
        None,
        gt=0,
        description=(
            "Cycle limit (> 0); reaching it before t_end is a failed run (exit 1). "
            "Absent = no limit."
        ),
    )
    ranks: tuple[CellCount, CellCount] | None = Field(
        None,
        description=(
            "MPI runs (mpiexec -n N spsim run): the grid's split into [px, py] blocks, one per "
            "rank (px * py = N, every block at least 3 x 3 cells); absent = the split with "
            "the shortest block sides (of equal ones, the one with more blocks along x). A "
            "run on one rank ignores it."
        ),
    )
    balance_every: int = Field(
        10,
        ge=0,
        description=(
            "MPI runs of sp and pic: every this many cycles, move the blocks' sides to "
            "where they share the work evenly (a particle in the flow costs several at "
            "rest), if that lightens the busiest blocks by 5 %; 0 = the blocks stay as "
            "they began. The fields and particles do not depend on it (the history's "
            "totals, the blocks' sums, only in their last digits)."
        ),
    )
    check: bool = Field(
        False,
        description=(
            "Verify the paper's invariants after every cycle (eqs. 8, 16 per cell and "
            "carried material; volume fractions summing to one before the cleanup; on a "
            "pure translation each material's density within its initial bounds (sp, "
            "egak; PIC is not monotone), less what the fragment cleanup may move it, a "
            "few hydro.fraction_cutoff; in a closed box each material's mass); a "
            "violation fails the run (exit 1)."
        ),
    )
    threads: int | None = Field(
        None,
        ge=1,
        description=(
            "Threads the kernels run in (>= 1, at most NUMBA_NUM_THREADS, by default the "
            "machine's cores); absent = all of them, shared among the MPI ranks on one "
            "machine. Results do not depend on it."
        ),
    )

    def _problems(self) -> list[Problem]:
        smallest = SMALLEST_DT * self.t_end
        return [
            ((key,), f"must be at least {smallest:.6g} ({SMALLEST_DT:g} run.t_end, the smallest "
                     f"time step a run takes before it stops as collapsed), is {value:.6g}")
            for key, value in (("dt_initial", self.dt_initial), ("dt_max", self.dt_max))
            if value is not None and value < smallest
        ]  # fmt: skip


class Mesh(_Model):
    """The fixed rectilinear grid. Lengths are in the deck's length unit."""

    geometry: Literal["planar", "rz"] = Field(
        "planar",
        description=(
            "'planar' (x, y) or 'rz' (axisymmetric: x is the axis z, y is the radius r >= 0)."
        ),
    )
    x: Interval = Field(description="Grid extent in x, [x_min, x_max] with x_min < x_max.")
    y: Interval = Field(
        description="Grid extent in y, [y_min, y_max] with y_min < y_max; for 'rz' y_min >= 0."
    )
    cells: tuple[CellCount, CellCount] = Field(description="Number of cells [nx, ny], each >= 1.")

    def _problems(self) -> list[Problem]:
        if self.geometry == "rz" and self.y[0] < 0:
            return [(("y", 0), "must be >= 0 with geometry 'rz' (y is the radius)")]
        return []


class Hydro(_Model):
    """Numerical parameters of the Lagrangian step and the remap (all optional)."""

    viscosity_quadratic: float = Field(
        1.0, ge=0, description="Quadratic artificial viscosity coefficient (>= 0)."
    )
    viscosity_linear: float = Field(
        0.0, ge=0, description="Linear artificial viscosity coefficient (>= 0)."
    )
    viscosity_limiter: bool = Field(
        True,
        description=(
            "Christensen's monotonic limiter: no viscosity where the velocity is locally linear "
            "(smooth compression), full viscosity at shocks."
        ),
    )
    volume_change_limit: float = Field(
        0.3,
        gt=0,
        lt=1,
        description="Largest relative change of a cell volume in one step, 0 < v < 1.",
    )
    remap_order: Literal[1, 2] = Field(
        2, description="Order of the remap advection: 1 (donor cell) or 2 (van Leer limited)."
    )
    fraction_cutoff: float = Field(
        1e-9,
        ge=0,
        lt=0.01,
        description=(
            "Material fragments with a smaller volume fraction are moved, mass and energy, "
            "into the neighbouring cell holding most of that material."
        ),
    )
    conserve_total_energy: bool = Field(
        True,
        description=(
            "Return the kinetic energy the momentum remap dissipates to the cells as internal "
            "energy, so total energy is conserved to round-off (false: CloverLeaf's scheme, "
            "which loses it)."
        ),
    )


class Wall(_Model):
    """Reflecting (symmetry) boundary; the r = 0 axis of an 'rz' grid is a wall."""

    kind: Literal["wall"] = Field("wall", description="Boundary kind.")


class Outflow(_Model):
    """Boundary through which material leaves freely."""

    kind: Literal["outflow"] = Field("outflow", description="Boundary kind.")


class Inflow(_Model):
    """Boundary with a prescribed incoming state."""

    kind: Literal["inflow"] = Field("inflow", description="Boundary kind.")
    material: str = Field(
        description="Name of the material that flows in (a [[material]] name, not a vacuum)."
    )
    rho: float = Field(gt=0, description="Density of the incoming material (> 0).")
    e: float | None = Field(
        None,
        ge=0,
        description=(
            "Specific internal energy (>= 0; Mie-Grueneisen: at least the cold curve's "
            "e_c(rho)); give exactly one of e, p."
        ),
    )
    p: float | None = Field(
        None,
        ge=0,
        description=(
            "Pressure (>= 0; Mie-Grueneisen: at least the cold curve's P_c(rho)); give "
            "exactly one of e, p."
        ),
    )
    u: Vector = Field((0.0, 0.0), description="Velocity [u_x, u_y] of the incoming material.")

    def _problems(self) -> list[Problem]:
        if (self.e is None) == (self.p is None):
            return [((), "give exactly one of e (specific internal energy) or p (pressure)")]
        return []


class Pressure(_Model):
    """Boundary with a prescribed pressure (p = 0 is a free surface)."""

    kind: Literal["pressure"] = Field("pressure", description="Boundary kind.")
    p: float = Field(0.0, ge=0, description="Prescribed pressure (>= 0).")


BoundarySide = Annotated[Wall | Outflow | Inflow | Pressure, Field(discriminator="kind")]


class Boundary(_Model):
    """Boundary condition of each side of the grid; every side defaults to a wall."""

    xmin: BoundarySide = Field(default_factory=Wall, description="Side x = x_min.")
    xmax: BoundarySide = Field(default_factory=Wall, description="Side x = x_max.")
    ymin: BoundarySide = Field(default_factory=Wall, description="Side y = y_min (the axis in rz).")
    ymax: BoundarySide = Field(default_factory=Wall, description="Side y = y_max.")


class IdealGas(_Model):
    """Ideal gas: P = (gamma - 1) rho e."""

    kind: Literal["ideal_gas"] = Field("ideal_gas", description="EOS kind.")
    gamma: float = Field(gt=1, description="Ratio of specific heats (> 1).")


class MieGruneisen(_Model):
    """Mie-Grueneisen type EOS: P = P_c(rho) + (gamma - 1) rho (e - e_c(rho)),
    P_c = rho0 c0^2 / n ((rho/rho0)^n - 1), e_c the matching cold energy."""

    kind: Literal["mie_gruneisen"] = Field("mie_gruneisen", description="EOS kind.")
    rho0: float = Field(gt=0, description="Reference density (> 0).")
    c0: float = Field(gt=0, description="Reference sound speed (> 0).")
    n: float = Field(gt=1, description="Exponent of the cold curve (> 1).")
    gamma: float = Field(gt=1, description="Grueneisen-type coefficient of the thermal part (> 1).")
    tension: bool = Field(
        False,
        description="Keep the cold terms for rho < rho0 (tension); false = they are zero there.",
    )


class Vacuum(_Model):
    """Vacuum: a material with no mass and zero pressure."""

    kind: Literal["vacuum"] = Field("vacuum", description="EOS kind.")


Eos = Annotated[IdealGas | MieGruneisen | Vacuum, Field(discriminator="kind")]


class Particles(_Model):
    """Particles that carry a material in the 'pic' and 'sp' methods (paper sections 3-9)."""

    per_cell: PerfectSquare = Field(
        4, description="Particles seeded per cell at t = 0, a perfect square (1, 4, 9, ...)."
    )
    max_per_cell: int = Field(
        16,
        le=2**31 - 1,
        description="Most particles of this material in one cell (>= per_cell, < 2^31).",
    )
    band: Literal["all", "interface"] = Field(
        "all",
        description=(
            "Where the material has particles: 'all' its cells, or only 'interface' cells "
            "(mixed cells and one layer of pure cells on each side, paper section 7)."
        ),
    )
    merge_distance: float = Field(
        1.0,
        ge=0,
        description=(
            "Two particles of the material in a cell closer than this are combined, in cell "
            "sizes (>= 0), if their boxes together fill their bounding box, the material fills "
            "the cell, or both boxes bound curved pieces (docs/sp-method.md, section 8)."
        ),
    )
    small_volume: float = Field(
        0.01,
        ge=0,
        description=(
            "A particle smaller than this, a fraction of the cell volume (>= 0), is combined "
            "with a neighbour whose box it completes."
        ),
    )

    def _problems(self) -> list[Problem]:
        if self.max_per_cell < self.per_cell:
            reason = f"must be >= per_cell ({self.per_cell}), is {self.max_per_cell}"
            return [(("max_per_cell",), reason)]
        return []


class Material(_Model):
    """A material: its name, equation of state and optional particles."""

    name: Annotated[str, AfterValidator(_usable_name)] = Field(
        min_length=1,
        description=(
            "Unique name that regions and inflows refer to (no '/', control characters or "
            "surrounding white space: it names output datasets)."
        ),
    )
    eos: Eos = Field(description="Equation of state, chosen by its 'kind'.")
    particles: Particles | None = Field(
        None,
        description="Particles for 'pic' / 'sp'; absent = a grid-only material.",
    )


class Everywhere(_Model):
    """The whole grid."""

    kind: Literal["everywhere"] = Field("everywhere", description="Shape kind.")


class Box(_Model):
    """An axis-aligned rectangle."""

    kind: Literal["box"] = Field("box", description="Shape kind.")
    x: Interval = Field(description="Extent in x, [x0, x1] with x0 < x1.")
    y: Interval = Field(description="Extent in y, [y0, y1] with y0 < y1.")


class Circle(_Model):
    """A disc (a sphere in 'rz' when centred on the axis)."""

    kind: Literal["circle"] = Field("circle", description="Shape kind.")
    center: Vector = Field((0.0, 0.0), description="Centre [x, y].")
    radius: float = Field(gt=0, description="Radius (> 0).")


class Annulus(_Model):
    """A ring r_inner <= |q - center| <= r_outer (a spherical shell in 'rz')."""

    kind: Literal["annulus", "shell"] = Field(
        "annulus", description="Shape kind ('shell' is an alias)."
    )
    center: Vector = Field((0.0, 0.0), description="Centre [x, y].")
    r_inner: float = Field(ge=0, description="Inner radius (>= 0).")
    r_outer: float = Field(description="Outer radius (> r_inner).")

    def _problems(self) -> list[Problem]:
        if self.r_outer <= self.r_inner:
            return [(("r_outer",), f"must be greater than r_inner ({self.r_inner})")]
        return []


class Polygon(_Model):
    """A simple polygon given by its vertices in order."""

    kind: Literal["polygon"] = Field("polygon", description="Shape kind.")
    points: list[Vector] = Field(
        min_length=3,
        description="Vertices [[x, y], ...], at least 3, of a simple polygon with an area.",
    )

    def _problems(self) -> list[Problem]:
        points = np.array(self.points)
        start, end = points, np.roll(points, -1, axis=0)
        edge = end - start
        n = len(points)
        for k in range(n):
            if not edge[k].any():
                return [(("points", (k + 1) % n), f"repeats the vertex before it {self.points[k]}")]
        if np.linalg.matrix_rank(points - points[0]) < 2:
            return [(("points",), "encloses no area (its vertices are on one line)")]
        for k in range(n):
            crossed = _crossed_edges(start, end, k)
            if crossed.size:
                reason = (
                    f"edges {k} and {int(crossed[0])} (edge k joins vertices k and k + 1) "
                    "cross or touch: the polygon must be simple (not self-intersecting)"
                )
                return [(("points",), reason)]
        extent = np.ptp(points, axis=0)
        twice_area = np.sum(start[:, 0] * end[:, 1] - end[:, 0] * start[:, 1])
        if not abs(twice_area) > 1e-12 * extent[0] * extent[1] or not np.all(extent > 0):
            return [(("points",), "encloses no area")]
        return []


def _side(p, q, r):
    """Sign of the turn p -> q -> r (0: on one line), for arrays of points r or q."""
    return np.sign(
        (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
        - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    )


def _on_segment(p, q, r):
    """Whether r, on the line through p and q, lies on the segment p-q."""
    return np.all((np.minimum(p, q) <= r) & (r <= np.maximum(p, q)), axis=-1)


def _crossed_edges(start: np.ndarray, end: np.ndarray, k: int) -> np.ndarray:
    """The edges after edge k that it crosses or touches; a neighbour (sharing a vertex)
    only if it folds back along edge k."""
    n = len(start)
    a, b = start[k], end[k]
    others = np.arange(k + 1, n)
    c, d = start[others], end[others]
    o1, o2, o3, o4 = _side(a, b, c), _side(a, b, d), _side(c, d, a), _side(c, d, b)
    hit = ((o1 * o2 < 0) & (o3 * o4 < 0)) | (
        ((o1 == 0) & _on_segment(a, b, c)) | ((o2 == 0) & _on_segment(a, b, d))
        | ((o3 == 0) & _on_segment(c, d, a)) | ((o4 == 0) & _on_segment(c, d, b))
    )  # fmt: skip
    neighbours = [(k + 1, b, a, end[(k + 1) % n])]  # edge k + 1 starts where edge k ends
    if k == 0:
        neighbours.append((n - 1, a, b, start[n - 1]))  # edge n - 1 ends where edge 0 starts
    for m, shared, mine, theirs in neighbours:
        if m in others:
            u, v = mine - shared, theirs - shared
            hit[others == m] = u[0] * v[1] == u[1] * v[0] and u @ v > 0
    return others[hit]


class HalfPlane(_Model):
    """The side of a line that the normal points away from: (q - point) . normal <= 0."""

    kind: Literal["half_plane"] = Field("half_plane", description="Shape kind.")
    point: Vector = Field(description="A point [x, y] on the boundary line.")
    normal: NonZeroVector = Field(
        description="Normal [n_x, n_y] of the line (non-zero), pointing out of the region."
    )


Shape = Annotated[
    Everywhere | Box | Circle | Annulus | Polygon | HalfPlane, Field(discriminator="kind")
]


class Region(_Model):
    """Initial state painted into a shape; regions are painted in deck order, later ones
    override earlier ones."""

    material: str = Field(description="Name of the material to paint (a [[material]] name).")
    shape: Shape = Field(description="Where to paint, chosen by its 'kind'.")
    rho: float = Field(ge=0, description="Density (>= 0; > 0 unless the material is vacuum).")
    e: float | None = Field(
        None,
        ge=0,
        description=(
            "Specific internal energy (>= 0; Mie-Grueneisen: at least the cold curve's "
            "e_c(rho)); give exactly one of e, p (vacuum: neither, or 0)."
        ),
    )
    p: float | None = Field(
        None,
        ge=0,
        description=(
            "Pressure (>= 0; Mie-Grueneisen: at least the cold curve's P_c(rho)); give "
            "exactly one of e, p (vacuum: neither, or 0)."
        ),
    )
    u: Vector = Field((0.0, 0.0), description="Velocity [u_x, u_y].")
    u_radial: float | None = Field(
        None,
        description="Radial speed about 'center' (negative = inwards); excludes a non-zero u.",
    )
    center: Vector = Field((0.0, 0.0), description="Centre [x, y] for u_radial.")

    def _problems(self) -> list[Problem]:
        problems: list[Problem] = []
        if self.e is not None and self.p is not None:
            problems.append(((), "give only one of e (specific internal energy) or p (pressure)"))
        if self.u_radial is not None and self.u != (0.0, 0.0):
            problems.append((("u_radial",), "cannot be combined with a non-zero u"))
        return problems


class CheckpointEvery(_Model):
    """How often a checkpoint is written: by simulation time, cycles and/or wall-clock
    minutes, whichever comes first."""

    time: float | None = Field(None, gt=0, description="Simulation time between checkpoints.")
    cycles: int | None = Field(None, gt=0, description="Cycles between checkpoints.")
    minutes: float | None = Field(None, gt=0, description="Wall-clock minutes between checkpoints.")

    def _problems(self) -> list[Problem]:
        if self.time is None and self.cycles is None and self.minutes is None:
            return [((), "give at least one of time, cycles, minutes")]
        return []


class Output(_Model):
    """What to write and how often."""

    dir: str | None = Field(
        None,
        description=(
            "Output folder, relative to the current directory; absent = 'out/<deck file stem>'. "
            "The command line's --out takes precedence."
        ),
    )
    every: float | None = Field(None, gt=0, description="Simulation time between snapshots (> 0).")
    every_cycles: int | None = Field(None, gt=0, description="Cycles between snapshots (> 0).")
    times: list[Annotated[float, Field(ge=0)]] = Field(
        default_factory=list,
        description="Simulation times of extra snapshots, increasing (beside every).",
    )
    checkpoint_every: CheckpointEvery | None = Field(
        None,
        description=(
            "Checkpoints (for --restart) every 'time' of simulation time, 'cycles' cycles "
            "and/or 'minutes' of wall-clock time; absent = only when stopped or failed."
        ),
    )
    particles: bool = Field(True, description="Write particle dumps (pic / sp).")
    progress_every: float = Field(
        5.0, gt=0, description="Wall-clock seconds between log lines when not on a terminal."
    )

    def _problems(self) -> list[Problem]:
        return [
            (("times", k), f"must be greater than the time before it ({self.times[k - 1]})")
            for k in range(1, len(self.times))
            if not self.times[k] > self.times[k - 1]
        ]


SIDES = ("xmin", "xmax", "ymin", "ymax")


class Diagnostic(_Model):
    """A reduction of the state recorded every cycle: a column of history.csv, and its
    maximum, time of maximum and final value in run.json."""

    name: str = Field(
        pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
        description="Column name in history.csv (letters, digits, underscores).",
    )
    kind: Literal["mean_density", "mass", "volume"] = Field(
        description=(
            "mean_density: the material's mass over its volume; mass: its mass; "
            "volume: its volume (in rz per radian)."
        )
    )
    material: str = Field(description="Name of the material (a [[material]] name).")


class Translation(_Model):
    """Exact solution: a material's initial region moved as a whole by a constant velocity
    (paper test 1); compared on the material's volume fraction."""

    kind: Literal["translation"] = Field("translation", description="Exact solution kind.")
    material: str = Field(
        description=(
            "The material whose volume fraction is compared (a [[material]] name); its one "
            "region must be a box or polygon painted last (planar geometry)."
        )
    )
    velocity: Vector = Field(description="Velocity [u_x, u_y] of the translation.")


class Riemann(_Model):
    """Exact solution: the Riemann problem of the deck's two states, split by its last
    half_plane region whose normal is along x (Sod's tube); compared on the density."""

    kind: Literal["riemann"] = Field("riemann", description="Exact solution kind.")


class SteadyShock(_Model):
    """Exact solution: a shock moving at constant speed along +x into still material
    (paper test 2); compared on the density."""

    kind: Literal["steady_shock"] = Field("steady_shock", description="Exact solution kind.")
    shock_speed: float = Field(gt=0, description="Shock speed along +x (> 0).")
    shock_start: float | None = Field(
        None, description="Shock position at t = 0; absent = the grid's x_min."
    )
    density: tuple[float, float] = Field(
        description="Densities [behind, ahead] of the shock, behind > ahead > 0."
    )
    plateau: Interval | None = Field(
        None,
        description=(
            "x range [x0, x1] behind the shock where the flatness of the density is measured "
            "(its standard deviation and largest deviation from the density behind)."
        ),
    )

    def _problems(self) -> list[Problem]:
        behind, ahead = self.density
        if not behind > ahead > 0:
            return [(("density",), "must be [behind, ahead] with behind > ahead > 0")]
        return []


class Sedov(_Model):
    """Exact solution: Sedov's point blast (spherical in 'rz', cylindrical in 'planar'),
    compared on the blast front's radius."""

    kind: Literal["sedov"] = Field("sedov", description="Exact solution kind.")
    energy: float = Field(
        gt=0,
        description=(
            "Blast energy (> 0): of the whole sphere in 'rz', per unit length of the whole "
            "cylinder in 'planar'."
        ),
    )
    density: float = Field(gt=0, description="Density of the still gas around the blast (> 0).")
    gamma: float = Field(gt=1, description="Ratio of specific heats of the gas (> 1).")
    center: Vector = Field((0.0, 0.0), description="Centre [x, y] of the blast.")


ExactSolution = Annotated[Translation | Riemann | SteadyShock | Sedov, Field(discriminator="kind")]


class Symmetry(_Model):
    """Spread of a cell field in thin radius shells about a centre (paper fig. 10): for
    each shell, max - min and the standard deviation of the cells whose centre is in it."""

    center: Vector = Field((0.0, 0.0), description="Centre [x, y] of the shells.")
    r: Interval = Field(
        description="Shells (laid from the centre) centred in r0 <= r < r1 are measured."
    )
    shell_width: float = Field(
        0.5, gt=0, description="Width of a shell as a fraction of the cell size dx (> 0)."
    )
    field: str = Field("density", description="Cell field of fields.h5 to measure.")


class ProfilePlot(_Model):
    """Cell values along a straight line, every method on one axes with the exact solution
    (paper figs. 8, 11)."""

    start: Vector = Field(description="Start point [x, y] of the line (its distance 0).")
    end: Vector = Field(description="End point [x, y] of the line.")
    field: str = Field("density", description="Cell field of fields.h5 to plot.")

    def _problems(self) -> list[Problem]:
        if self.start == self.end:
            return [(("end",), "must differ from start")]
        return []


class RadialPlot(_Model):
    """Every cell's value against its distance from a centre, one panel per method
    (paper fig. 10)."""

    center: Vector = Field((0.0, 0.0), description="Centre [x, y].")
    r: Interval | None = Field(None, description="Radius range [r0, r1] shown; absent = all.")
    field: str = Field("density", description="Cell field of fields.h5 to plot.")


class MapPlot(_Model):
    """A 2D colour map of a cell field, the methods side by side (paper figs. 7, 13)."""

    field: str = Field("density", description="Cell field of fields.h5 to plot.")
    time: float | None = Field(
        None, ge=0, description="Show the snapshot nearest this time; absent = the final one."
    )
    particles: bool = Field(
        False, description="Overlay the particles (pic, sp; needs output.particles)."
    )
    x: Interval | None = Field(None, description="x range [x0, x1] shown; absent = the grid.")
    y: Interval | None = Field(None, description="y range [y0, y1] shown; absent = the grid.")


class Plots(_Model):
    """The plots `spsim compare` draws (PNG files beside compare.md); each is optional."""

    profile: ProfilePlot | None = Field(None, description="Profile along a line: profile.png.")
    radial: RadialPlot | None = Field(None, description="Values against radius: radial.png.")
    map: MapPlot | None = Field(None, description="2D maps side by side: map.png.")
    history: list[str] = Field(
        default_factory=list,
        description="history.csv columns plotted against time, one panel each: history.png.",
    )


Method = Literal["egak", "pic", "sp"]


class Compare(_Model):
    """What `spsim compare` measures and plots; `spsim run` ignores this table."""

    methods: list[Method] = Field(
        ["sp", "pic", "egak"],
        min_length=1,
        description="Methods compared when --methods is not given.",
    )
    exact: ExactSolution | None = Field(
        None, description="Exact solution to measure the final state against, by its 'kind'."
    )
    density_bounds: bool = Field(
        False,
        description=(
            "Report the final density's over- and undershoot of the initial bounds (the "
            "densities of the regions and inflows)."
        ),
    )
    symmetry: Symmetry | None = Field(None, description="Symmetry spread in radius shells.")
    history_max: list[str] = Field(
        default_factory=list,
        description=(
            "history.csv columns whose largest value, its time and (pic, sp) the particle "
            "count then are reported."
        ),
    )
    history_final: list[str] = Field(
        default_factory=list, description="history.csv columns whose final value is reported."
    )
    plot: Plots = Field(default_factory=Plots, description="Plots.")

    def _problems(self) -> list[Problem]:
        if len(set(self.methods)) != len(self.methods):
            return [(("methods",), "lists a method twice")]
        return []


def _cold_curve_problems(state, eos, where: tuple) -> list[Problem]:
    """A Mie-Grueneisen state (a region's or an inflow's rho and e or p) below its cold
    curve (e < e_c(rho), or p < P_c(rho)): a negative thermal energy, which no step of a
    run corrects."""
    if not isinstance(eos, MieGruneisen) or state.rho <= 0:
        return []
    from spsim.eos import mie_gruneisen_cold

    cold = mie_gruneisen_cold.py_func  # plain Python: validation compiles nothing
    p_cold, e_cold, _ = cold(state.rho, eos.rho0, eos.c0, eos.n, eos.tension)
    if state.e is not None and state.e < e_cold:
        reason = (f"is below the cold curve of its material at rho = {state.rho:g} "
                  f"(e_c = {e_cold:.6g}): a negative thermal energy")  # fmt: skip
        return [((*where, "e"), reason)]
    if state.p is not None and state.p < p_cold:
        reason = (f"is below the cold curve of its material at rho = {state.rho:g} "
                  f"(P_c = {p_cold:.6g}): a negative thermal energy")  # fmt: skip
        return [((*where, "p"), reason)]
    return []


class Deck(_Model):
    """A complete spsim input deck."""

    run: Run = Field(description="What to run and for how long.")
    mesh: Mesh = Field(description="The grid.")
    hydro: Hydro = Field(default_factory=Hydro, description="Numerical parameters.")
    boundary: Boundary = Field(default_factory=Boundary, description="Boundary conditions.")
    material: list[Material] = Field(
        min_length=1, description="The materials ([[material]] tables), names unique."
    )
    region: list[Region] = Field(
        min_length=1, description="The initial state ([[region]] tables), painted in order."
    )
    output: Output = Field(default_factory=Output, description="Output settings.")
    diagnostic: list[Diagnostic] = Field(
        default_factory=list, description="Reductions recorded every cycle ([[diagnostic]] tables)."
    )
    compare: Compare | None = Field(
        None, description="What `spsim compare` measures and plots; ignored by `spsim run`."
    )

    def _problems(self) -> list[Problem]:
        problems: list[Problem] = []
        eos_of: dict[str, Eos] = {}
        for i, material in enumerate(self.material):
            if material.name in eos_of:
                problems.append((("material", i, "name"), "duplicate material name"))
            eos_of.setdefault(material.name, material.eos)
        unknown = f"no such material (materials: {', '.join(eos_of)})"
        for side in SIDES:
            condition = getattr(self.boundary, side)
            if not isinstance(condition, Inflow):
                continue
            eos = eos_of.get(condition.material)
            if eos is None:
                problems.append((("boundary", side, "material"), unknown))
            elif isinstance(eos, Vacuum):
                reason = "is a vacuum material: nothing flows in (a vacuum side is an outflow)"
                problems.append((("boundary", side, "material"), reason))
            else:
                problems += _cold_curve_problems(condition, eos, ("boundary", side))
        for i, region in enumerate(self.region):
            eos = eos_of.get(region.material)
            if eos is None:
                problems.append((("region", i, "material"), unknown))
            elif isinstance(eos, Vacuum):
                if region.rho != 0:
                    problems.append((("region", i, "rho"), "must be 0 for a vacuum material"))
                for key in ("e", "p"):
                    if getattr(region, key) not in (None, 0.0):
                        reason = "must be 0 or left out for a vacuum material (it has none)"
                        problems.append((("region", i, key), reason))
            else:
                if region.rho <= 0:
                    reason = "must be greater than 0 (only a vacuum material may have rho = 0)"
                    problems.append((("region", i, "rho"), reason))
                if region.e is None and region.p is None:
                    reason = "give e (specific internal energy) or p (pressure)"
                    problems.append((("region", i), reason))
                else:
                    problems += _cold_curve_problems(region, eos, ("region", i))
        taken = {"time", "dt", "cycle", "mass", "momentum_x", "momentum_y", "internal_energy",
                 "kinetic_energy", "total_energy", "fraction_sum_error", "particles",
                 "floor_energy"}  # fmt: skip
        taken |= {f"{q}_{name}" for name in eos_of for q in ("mass", "internal_energy")}
        for i, diagnostic in enumerate(self.diagnostic):
            if diagnostic.material not in eos_of:
                problems.append((("diagnostic", i, "material"), unknown))
            if diagnostic.name in taken:
                problems.append((("diagnostic", i, "name"), "is already a history column"))
            taken.add(diagnostic.name)
        for i, material in enumerate(self.material):
            if material.particles is None:
                continue
            if isinstance(material.eos, Vacuum):
                reason = "a vacuum material has no particles"
                problems.append((("material", i, "particles"), reason))
            if self.run.method == "pic" and material.particles.band != "all":
                reason = "near-interface particles (section 7) need run.method = 'sp'"
                problems.append((("material", i, "particles", "band"), reason))
        for k, time in enumerate(self.output.times):
            if time > self.run.t_end:
                reason = f"is after run.t_end = {self.run.t_end}: the run never reaches it"
                problems.append((("output", "times", k), reason))
        if self.run.method != "egak" and all(m.particles is None for m in self.material):
            reason = "needs particles: give at least one material a particles table"
            problems.append((("run", "method"), reason))
        if (
            self.mesh.geometry == "rz"
            and self.mesh.y[0] == 0.0
            and self.boundary.ymin.kind != "wall"
        ):
            problems.append((("boundary", "ymin", "kind"), "must be 'wall': it is the rz axis"))
        if self.compare is not None:
            problems += self._compare_problems(self.compare, sorted(taken | {"particles"}))
        return problems

    def _compare_problems(self, compare: Compare, columns: list[str]) -> list[Problem]:
        """Problems of the [compare] table that involve the rest of the deck."""
        problems: list[Problem] = []
        names = [material.name for material in self.material]
        fields = ["density", "pressure", "specific_internal_energy", "sound_speed"]
        if len(names) > 1:
            fields.append("mixed")
            for quantity in ("volume_fraction", "density", "specific_internal_energy"):
                fields += [f"{quantity}_{name}" for name in names]
        for key in ("history_max", "history_final"):
            for i, column in enumerate(getattr(compare, key)):
                if column not in columns:
                    reason = f"no such history.csv column (columns: {', '.join(columns)})"
                    problems.append((("compare", key, i), reason))
        for i, column in enumerate(compare.plot.history):
            if column not in columns:
                reason = f"no such history.csv column (columns: {', '.join(columns)})"
                problems.append((("compare", "plot", "history", i), reason))
        where_fields = [(("compare", "symmetry"), compare.symmetry)] + [
            (("compare", "plot", kind), getattr(compare.plot, kind))
            for kind in ("profile", "radial", "map")
        ]
        for loc, table in where_fields:
            if table is not None and table.field not in fields:
                reason = f"no such cell field (fields: {', '.join(fields)})"
                problems.append(((*loc, "field"), reason))
        exact = compare.exact
        if isinstance(exact, Translation):
            problems += self._translation_problems(exact, names)
        if isinstance(exact, Sedov) and exact.center != (0.0, 0.0) and self.mesh.geometry == "rz":
            problems.append((("compare", "exact", "center"), "must be [0, 0] in 'rz' geometry"))
        return problems

    def _translation_problems(self, exact: Translation, names: list[str]) -> list[Problem]:
        """A translation is measured exactly for one box or polygon region painted last."""
        loc = ("compare", "exact", "material")
        if exact.material not in names:
            return [(loc, f"no such material (materials: {', '.join(names)})")]
        if self.mesh.geometry != "planar":
            return [(("compare", "exact", "kind"), "translation needs geometry 'planar'")]
        mine = [i for i, region in enumerate(self.region) if region.material == exact.material]
        last = len(self.region) - 1
        if mine != [last] or self.region[last].shape.kind not in ("box", "polygon"):
            reason = "translation needs the material's one region, a box or polygon, painted last"
            return [(loc, reason)]
        return []
