"""Face volume fluxes of the Lagrangian motion and the cell volumes of a sweep."""

import numba


@numba.njit(cache=True, parallel=True, error_model="numpy")
def volume_fluxes(dt, xarea, yarea, xvel0, yvel0, xvel1, yvel1, volume_flux_x, volume_flux_y):
    """Volume swept by every face during the step (positive towards +x / +y).

    The face velocity is the mean of its two nodes at the start and end of the
    step, as in the PdV kernel, so the remap undoes exactly the Lagrangian
    volume change.  Fluxes are computed on ghost faces too.
    """
    ni, nj = xvel0.shape
    for i in numba.prange(ni):
        for j in range(nj - 1):
            volume_flux_x[i, j] = (
                0.25 * dt * xarea[i, j]
                * (xvel0[i, j] + xvel0[i, j + 1] + xvel1[i, j] + xvel1[i, j + 1])
            )  # fmt: skip
    for i in numba.prange(ni - 1):
        for j in range(nj):
            volume_flux_y[i, j] = (
                0.25 * dt * yarea[i, j]
                * (yvel0[i, j] + yvel0[i + 1, j] + yvel1[i, j] + yvel1[i + 1, j])
            )  # fmt: skip


@numba.njit(cache=True, parallel=True, error_model="numpy")
def sweep_volumes(di, dj, first_sweep, volume, volume_flux_x, volume_flux_y, pre_vol, post_vol):
    """Cell volumes before and after the sweep in direction (di, dj).

    The first sweep starts from the Lagrangian volume V + div_x + div_y and
    removes its own direction's divergence; the second ends on the grid's V.
    """
    ni, nj = volume.shape
    for i in numba.prange(ni - 1):
        for j in range(nj - 1):
            div_x = volume_flux_x[i + 1, j] - volume_flux_x[i, j]
            div_y = volume_flux_y[i, j + 1] - volume_flux_y[i, j]
            own, other = (div_x, div_y) if di == 1 else (div_y, div_x)
            pre_vol[i, j] = volume[i, j] + own + (other if first_sweep else 0.0)
            post_vol[i, j] = pre_vol[i, j] - own
