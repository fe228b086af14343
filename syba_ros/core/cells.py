"""
Grid cells of an image: which cell a point falls in, and per-cell medians.

See docs/architecture.md, "Files by responsibility".
"""
import numpy as np


def cell_index(points: np.ndarray, image_size, rows: int, cols: int) -> np.ndarray:
    """
    Return the cell (row-major) of each point on a rows x cols grid over the image, as (N,).

    ``image_size`` is (width, height); points outside count in the nearest cell.
    """
    width, height = (max(side, 1) for side in image_size)
    col = np.clip((points[:, 0] * cols / width).astype(np.int64), 0, cols - 1)
    row = np.clip((points[:, 1] * rows / height).astype(np.int64), 0, rows - 1)
    return row * cols + col


def cell_medians(values, cells, n_cells: int, min_count: int = 1) -> np.ndarray:
    """
    Return the median of the values of each cell index, as (n_cells,).

    nan where a cell holds fewer than min_count values.
    """
    medians = np.full(n_cells, np.nan, np.float32)
    if not len(values):
        return medians
    order = np.lexsort((values, cells))
    values, cells = values[order], cells[order]
    unique, start, count = np.unique(cells, return_index=True, return_counts=True)
    median = 0.5 * (values[start + (count - 1) // 2] + values[start + count // 2])
    enough = count >= min_count
    medians[unique[enough]] = median[enough]
    return medians


def cell_lengths(field, rows: int, cols: int, cells=None) -> np.ndarray:
    """
    Return (rows * cols,) the median vector length of a MotionField per grid cell, px.

    nan for an empty cell; a vector counts in the cell of its midpoint (``cells``: each
    vector's cell when known already).
    """
    if cells is None:
        midpoints = 0.5 * (field.prev_points + field.cur_points)
        cells = cell_index(midpoints, field.image_size, rows, cols)
    return cell_medians(field.magnitude, cells, rows * cols)
