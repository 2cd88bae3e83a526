"""The hash of an integer grid cell to a bucket of a table of 2^k buckets: on the device
(``hash_cell``) for the grain grid and the mesh walls' triangle grids, and on the host
(``hash_cells``) where a mesh's triangle grid is built, so both put a cell in the same bucket.
"""
import numpy as np
import taichi as ti


@ti.func
def hash_cell(c, n_buckets: ti.template()):
    """The bucket of integer cell ``c`` in a table of ``n_buckets`` (a power of 2); the mesh
    grids use it too (and ``hash_cells`` on the host)."""
    h = (ti.cast(c[0], ti.u32) * ti.u32(73856093)) ^ (ti.cast(c[1], ti.u32) * ti.u32(19349663)) \
        ^ (ti.cast(c[2], ti.u32) * ti.u32(83492791))
    return ti.cast(h & ti.u32(n_buckets - 1), ti.i32)


def hash_cells(cells: np.ndarray, n_buckets: int) -> np.ndarray:
    """The bucket of integer cells (M, 3): the device's ``hash_cell``."""
    c = cells.astype(np.int64).astype(np.uint32)
    h = (c[:, 0] * np.uint32(73856093)) ^ (c[:, 1] * np.uint32(19349663)) ^ (c[:, 2] * np.uint32(83492791))
    return (h & np.uint32(n_buckets - 1)).astype(np.int64)
