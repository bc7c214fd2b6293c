"""The cell grid of a rebuild: its extent, the spheres binned into its cells, cell ranges.

Cells are cubes of side ``h`` [m] from the lower corner ``lo`` of the spheres' bounding box,
numbered ``x + nx (y + ny z)``; a cell's spheres are a contiguous range of ``cell_items``
(a counting sort, so the order is deterministic).
"""
import math

import numpy as np
from numba import njit

from ..jit import JIT


@njit(**JIT)
def sphere_grid(pos, n, cell_size, max_cells):
    """Origin ``lo`` (a 3-tuple) and dimensions of a cell grid over ``pos[:n]``; the cell size
    grows when the bounding box would need more than ``max_cells`` cells."""
    x0 = y0 = z0 = np.inf
    x1 = y1 = z1 = -np.inf
    for i in range(n):
        x0 = min(x0, pos[i, 0])
        y0 = min(y0, pos[i, 1])
        z0 = min(z0, pos[i, 2])
        x1 = max(x1, pos[i, 0])
        y1 = max(y1, pos[i, 1])
        z1 = max(z1, pos[i, 2])
    h = cell_size
    while True:
        nx = int((x1 - x0) / h) + 1
        ny = int((y1 - y0) / h) + 1
        nz = int((z1 - z0) / h) + 1
        if nx * ny * nz <= max_cells:
            return (x0, y0, z0), h, nx, ny, nz
        h *= 1.25


@njit(**JIT)
def bin_spheres(pos, n, lo, h, nx, ny, nz, work):
    """Counting sort of spheres into cells: cell ``c`` holds
    ``cell_items[cell_start[c]:cell_start[c+1]]``, in increasing sphere order."""
    ncell = nx * ny * nz
    start = work.cell_start
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        ix = min(nx - 1, int((pos[i, 0] - lo[0]) / h))
        iy = min(ny - 1, int((pos[i, 1] - lo[1]) / h))
        iz = min(nz - 1, int((pos[i, 2] - lo[2]) / h))
        c = ix + nx * (iy + ny * iz)
        work.sphere_cell[i] = c
        start[c] += 1
    for c in range(1, ncell):
        start[c] += start[c - 1]
    start[ncell] = n
    for i in range(n - 1, -1, -1):
        c = work.sphere_cell[i]
        start[c] -= 1
        work.cell_items[start[c]] = i


@njit(**JIT)
def cell_range(x0, x1, lo, h, n):
    """First and last cell index along one axis (cells of size ``h`` [m] from ``lo``, clamped
    to ``0 .. n-1``; empty when the interval misses the grid) of the interval ``[x0, x1]``."""
    return max(0, int(math.floor((x0 - lo) / h))), min(n - 1, int(math.floor((x1 - lo) / h)))


@njit(**JIT)
def prefix_sum(row, n):
    row[0] = 0
    for i in range(n):
        row[i + 1] += row[i]
