"""Sphere-tool list: the tool's own Verlet list of (sphere, triangle) candidates.

The tool (a translating :class:`~.mesh.Mesh`) has a list of (sphere, triangle) candidates of
its own, so that its motion never forces a rebuild of the sphere-pair lists. Triangles are
binned in the cell grid of the last sphere rebuild, with their bounding box grown by
``r_max + tool_skin + max_skin/2`` (spheres may have moved up to half their skin since they
were binned); each sphere then tests the triangles of its cell. The list is rebuilt after every
sphere rebuild and whenever ``|tool displacement| + (largest sphere displacement since the
list was built) > tool_skin/2``.
"""
import math

from numba import njit, prange

from ..jit import JIT
from ..mesh import triangle_closest
from ..state import BIN_OVERFLOW, C_NEED_TOOL_REBUILD, C_REQUIRED, C_TOOL_REBUILDS, OK, TOOL_OVERFLOW
from ..vec import dot, sub
from .cells import cell_range, prefix_sum
from .history import history_lost, restore_history, save_history


@njit(**JIT)
def _triangle_cells(mesh, t, c, margin, grid, dims):
    """First and last cell index along axis ``c`` of triangle ``t``'s box grown by ``margin``
    (clamped to the grid; empty when the box misses the grid)."""
    vmin = math.inf
    vmax = -math.inf
    for i in range(3):
        x = mesh.origin[c] + mesh.vertices[mesh.triangles[t, i], c]
        vmin = min(vmin, x)
        vmax = max(vmax, x)
    return cell_range(vmin - margin, vmax + margin, grid[c], grid[3], dims[c])


@njit(**JIT)
def _bin_triangles(mesh, work, bins, margin):
    """Counting sort of triangles into the cells their grown bounding boxes overlap."""
    grid, dims = work.grid, work.dims
    ncell = dims[0] * dims[1] * dims[2]
    start = bins.start
    for c in range(ncell + 1):
        start[c] = 0
    nt = mesh.triangles.shape[0]
    for fill in range(2):
        total = 0
        for t in range(nt):
            x0, x1 = _triangle_cells(mesh, t, 0, margin, grid, dims)
            y0, y1 = _triangle_cells(mesh, t, 1, margin, grid, dims)
            z0, z1 = _triangle_cells(mesh, t, 2, margin, grid, dims)
            for z in range(z0, z1 + 1):
                for y in range(y0, y1 + 1):
                    for x in range(x0, x1 + 1):
                        cell = x + dims[0] * (y + dims[1] * z)
                        if fill:
                            bins.items[start[cell]] = t
                            start[cell] += 1
                        else:
                            start[cell + 1] += 1
                        total += 1
        if not fill:
            if total > bins.items.shape[0]:
                return total
            prefix_sum(start, ncell)
    # the fill pass advanced every start[c] to the end of cell c: shift back
    for c in range(ncell, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    bins.n[0] = total
    return 0


@njit(parallel=True, **JIT)
def _tool_pass(spheres, mesh, work, bins, tool_skin, row, tb, fill):
    """Count or write the triangles within ``r + tool_skin`` of every sphere."""
    n = spheres.radius.shape[0]
    pos, rad, cell = spheres.pos, spheres.radius, work.sphere_cell
    start, items = bins.start, bins.items
    ox, oy, oz = mesh.origin[0], mesh.origin[1], mesh.origin[2]
    for s in prange(n):
        k = row[s] if fill else 0
        c = cell[s]
        if start[c + 1] > start[c]:
            p = (pos[s, 0] - ox, pos[s, 1] - oy, pos[s, 2] - oz)
            cut = rad[s] + tool_skin
            for q in range(start[c], start[c + 1]):
                t = items[q]
                closest, _ = triangle_closest(mesh, t, p)
                d = sub(p, closest)
                if dot(d, d) < cut * cut:
                    if fill:
                        tb[k] = t
                    k += 1
        if not fill:
            row[s + 1] = k


@njit(**JIT)
def rebuild_tool_list(spheres, mesh, tool_contacts, hbuf, work, bins, settings, counters,
                      largest_disp):
    """Rebuild the sphere-tool list; returns a status (overflows leave the old list intact)."""
    ns = spheres.radius.shape[0]
    margin = 0.0
    for s in range(ns):
        margin = max(margin, spheres.radius[s])
    margin += settings.tool_skin + 0.5 * settings.max_skin
    need = _bin_triangles(mesh, work, bins, margin)
    if need > 0:
        counters[C_REQUIRED] = need
        return BIN_OVERFLOW
    row = tool_contacts.row
    _tool_pass(spheres, mesh, work, bins, settings.tool_skin, work.counts, tool_contacts.b, False)
    prefix_sum(work.counts, ns)
    n = work.counts[ns]
    if n > tool_contacts.a.shape[0] or n > hbuf.a.shape[0]:
        counters[C_REQUIRED] = n
        return TOOL_OVERFLOW
    save_history(tool_contacts, hbuf, ns, False, work.ibuf)
    for i in range(ns + 1):
        row[i] = work.counts[i]
    tool_contacts.n[0] = n
    _tool_pass(spheres, mesh, work, bins, settings.tool_skin, row, tool_contacts.b, True)
    restore_history(tool_contacts, hbuf, ns, False)
    if history_lost(tool_contacts, hbuf) != 0:
        raise RuntimeError("sphere-tool rebuild lost active contacts")
    for c in range(3):
        mesh.ref[c] = mesh.origin[c]
    mesh.ref[3] = largest_disp
    counters[C_TOOL_REBUILDS] += 1
    counters[C_NEED_TOOL_REBUILD] = 0
    return OK
