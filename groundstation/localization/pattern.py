"""The printed floor: tile geometry, grid layout and the tile codec (paper section III, eq. 2).

Conventions (docs/localization.md): tile (i, j) has its centre at (i * s, j * s) in the room
frame and its axes (u, v) along room (x, y). Inside the black frame, a 3 x 3 grid of cells:
row 0 (top, +v) holds x0 x1 x2, row 1 holds y0 y1 y2, row 2 is the orientation mark (col 0
white, cols 1 and 2 one black bar that also fills the gap between them). A black cell is a 1:

    x = x0 + 2 x1 + 4 x2,    y = y0 + 2 y1 + 4 y2                            (eq. 2)

Every black area of a tile is an axis-aligned rectangle (`black_rectangles_m`): the renderer,
the printable sheet and the detector's sampling template are all derived from that one list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from groundstation.config import require

BITS_PER_AXIS = 3
CODES_PER_AXIS = 2**BITS_PER_AXIS  # 8: the largest grid one code can address

TileCells = tuple[tuple[bool, bool, bool], tuple[bool, bool, bool], tuple[bool, bool, bool]]
"""3 x 3 cells, row 0 at the top (+v), col 0 at the left (-u); True is black."""

Rect = tuple[float, float, float, float]
"""An axis-aligned rectangle (u_min, v_min, u_max, v_max) in metres, tile coordinates."""

ORIENTATION_ROW: tuple[bool, bool, bool] = (False, True, True)
"""Row 2 of every tile: col 0 white, cols 1-2 covered by the orientation bar."""


def encode_tile(i: int, j: int) -> TileCells:
    """The 3 x 3 cells of tile (i, j), i and j in 0..7 (eq. 2); row 2 is the bar's row."""
    for name, value in (("i", i), ("j", j)):
        if not 0 <= value < CODES_PER_AXIS:
            raise ValueError(f"tile index {name}={value} outside 0..{CODES_PER_AXIS - 1}")
    x_bits = (bool(i & 1), bool(i & 2), bool(i & 4))
    y_bits = (bool(j & 1), bool(j & 2), bool(j & 4))
    return (x_bits, y_bits, ORIENTATION_ROW)


BIT_WEIGHTS = (1, 2, 4)
"""2^0, 2^1, 2^2 of eq. (2), for x0 x1 x2 (and y0 y1 y2) in cols 0, 1, 2."""


def code_from_bits(x_bits: NDArray[np.bool_], y_bits: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Eq. (2) over arrays: bits (..., 3) in cols 0..2 -> codes (..., 2) as (i, j)."""
    weights = np.array(BIT_WEIGHTS, dtype=np.intp)
    return np.stack([x_bits.astype(np.intp) @ weights, y_bits.astype(np.intp) @ weights], axis=-1)


def decode_cells(cells: object) -> tuple[int, int] | None:
    """Read (i, j) from 3 x 3 cells (True is black), or None unless row 2 is the bar's row.

    `cells` must already be in the tile's own orientation; anything that is not a 3 x 3
    grid of booleans is None.
    """
    try:
        rows = [[bool(c) for c in row] for row in cells]  # type: ignore[attr-defined]
    except TypeError:
        return None
    if len(rows) != 3 or any(len(row) != 3 for row in rows):
        return None
    if tuple(rows[2]) != ORIENTATION_ROW:
        return None
    i, j = code_from_bits(np.array(rows[0]), np.array(rows[1]))
    return int(i), int(j)


@dataclass(frozen=True)
class FloorPattern:
    """The grid of printed tiles on the floor; every default is docs/ground-pattern.md's."""

    tiles_x: int = 8
    """Number of tiles along room x (codes i = 0 .. tiles_x - 1)."""
    tiles_y: int = 8
    """Number of tiles along room y (codes j = 0 .. tiles_y - 1)."""
    spacing_m: float = 0.50
    """Distance between neighbouring tile centres."""
    tile_side_m: float = 0.200
    """Outer side A of the black frame."""
    frame_width_m: float = 0.020
    cell_side_m: float = 0.040
    cell_gap_m: float = 0.010
    """White gap between neighbouring cells and between the outer cells and the frame."""

    def __post_init__(self) -> None:
        for name in ("tiles_x", "tiles_y"):
            count = getattr(self, name)
            require(
                1 <= count <= CODES_PER_AXIS, name, f"must be in 1..{CODES_PER_AXIS} (3 bits)"
            )
        for name in ("spacing_m", "tile_side_m", "frame_width_m", "cell_side_m", "cell_gap_m"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, name, "must be a positive length")
        inner_m = 2 * self.frame_width_m + 4 * self.cell_gap_m + 3 * self.cell_side_m
        require(
            math.isclose(inner_m, self.tile_side_m, rel_tol=1e-9, abs_tol=1e-12),
            "tile_side_m",
            "must equal 2 * frame_width_m + 4 * cell_gap_m + 3 * cell_side_m "
            f"({inner_m:g} m)",
        )
        require(
            self.spacing_m > self.tile_side_m,
            "spacing_m",
            "must exceed tile_side_m (tiles may not touch)",
        )

    @property
    def white_side_m(self) -> float:
        """Side of the white square inside the frame."""
        return self.tile_side_m - 2 * self.frame_width_m

    @property
    def cell_pitch_m(self) -> float:
        """Distance between neighbouring cell centres."""
        return self.cell_side_m + self.cell_gap_m

    @property
    def codes(self) -> list[tuple[int, int]]:
        """Every tile on this floor, i-major."""
        return [(i, j) for i in range(self.tiles_x) for j in range(self.tiles_y)]

    def contains(self, tile: tuple[int, int]) -> bool:
        """Whether code (i, j) is laid on this floor."""
        i, j = tile
        return 0 <= i < self.tiles_x and 0 <= j < self.tiles_y

    def tile_centre_m(self, i: int, j: int) -> tuple[float, float]:
        """Room (x, y) of the centre of tile (i, j)."""
        return i * self.spacing_m, j * self.spacing_m

    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the printed area (outer frame edges)."""
        half = self.tile_side_m / 2
        return (
            -half,
            -half,
            (self.tiles_x - 1) * self.spacing_m + half,
            (self.tiles_y - 1) * self.spacing_m + half,
        )

    def cell_centre_m(self, row: int, col: int) -> tuple[float, float]:
        """Tile coordinates (u, v) of the centre of cell (row, col)."""
        return (col - 1) * self.cell_pitch_m, (1 - row) * self.cell_pitch_m

    def black_rectangles_m(self, i: int, j: int) -> list[Rect]:
        """The black areas of tile (i, j) as non-overlapping rectangles in tile coordinates."""
        a = self.tile_side_m / 2
        w = self.frame_width_m
        frame = [
            (-a, a - w, a, a),  # top strip, full width
            (-a, -a, a, -a + w),  # bottom strip, full width
            (-a, -a + w, -a + w, a - w),  # left strip, between the two
            (a - w, -a + w, a, a - w),  # right strip
        ]
        half_cell = self.cell_side_m / 2
        cells: list[Rect] = []
        for row, bits in enumerate(encode_tile(i, j)[:2]):
            for col, black in enumerate(bits):
                if black:
                    u, v = self.cell_centre_m(row, col)
                    cells.append((u - half_cell, v - half_cell, u + half_cell, v + half_cell))
        # The bar: cells (2, 1) and (2, 2) and the gap between them, one rectangle.
        u1, v2 = self.cell_centre_m(2, 1)
        u2, _ = self.cell_centre_m(2, 2)
        bar = (u1 - half_cell, v2 - half_cell, u2 + half_cell, v2 + half_cell)
        return [*frame, *cells, bar]

    def is_black_m(self, i: int, j: int, u_m: float, v_m: float) -> bool:
        """Whether tile point (u, v) of tile (i, j) is printed black (outside the tile: no)."""
        return any(
            u0 <= u_m <= u1 and v0 <= v_m <= v1
            for (u0, v0, u1, v1) in self.black_rectangles_m(i, j)
        )

    def scaled_to(self, tile_side_m: float) -> FloorPattern:
        """The same layout with every tile dimension scaled to a new outer side."""
        k = tile_side_m / self.tile_side_m
        return FloorPattern(
            tiles_x=self.tiles_x,
            tiles_y=self.tiles_y,
            spacing_m=self.spacing_m,
            tile_side_m=tile_side_m,
            frame_width_m=self.frame_width_m * k,
            cell_side_m=self.cell_side_m * k,
            cell_gap_m=self.cell_gap_m * k,
        )
