"""The printed floor: tile geometry, grid layout and the tile codec (paper section III, eq. 2).

Conventions (docs/localization.md): tile (i, j) has its centre at (i * s, j * s) in the room
frame and its axes (u, v) along room (x, y). Inside the black frame, a 3 x 3 grid of cells:
row 0 (top, +v) holds x0 x1 x2, row 1 holds y0 y1 y2, row 2 is the orientation mark (col 0
white, cols 1 and 2 one black bar that also fills the gap between them). A black cell is a 1:

    x = x0 + 2 x1 + 4 x2,    y = y0 + 2 y1 + 4 y2                            (eq. 2)

That is the default code, "paper". For larger rooms the "extended" code keeps the frame and
the bar and carries 5 bits per axis and 4 check bits in 4 x 4 cells (`EXTENDED_CODE`).
Every black area of a tile is an axis-aligned rectangle (`black_rectangles_m`): the renderer,
the printable sheet and the detector's sampling template are all derived from that one list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from groundstation.config import require

Cell = tuple[int, int]
"""(row, col) of a cell: row 0 at the top (+v), col 0 at the left (-u)."""

TileCells = tuple[tuple[bool, ...], ...]
"""n x n cells, row 0 at the top (+v), col 0 at the left (-u); True is black."""

Rect = tuple[float, float, float, float]
"""An axis-aligned rectangle (u_min, v_min, u_max, v_max) in metres, tile coordinates."""


@dataclass(frozen=True)
class TileCode:
    """A tile family: where each bit of (i, j) and each check bit sits among n x n cells.

    Every family keeps the paper's frame and its orientation bar over the last two cells of
    the bottom row (the one black gap between cells); every cell that carries no bit is white.
    Check bit k is the parity of the data bits whose `check_columns` entry has bit k set, so
    a reading is valid only when every check holds.
    """

    name: str
    cells_per_side: int
    x_cells: tuple[Cell, ...]
    """Cells of x0, x1, ...: x = sum of 2^m x_m (eq. 2)."""
    y_cells: tuple[Cell, ...]
    check_cells: tuple[Cell, ...] = ()
    check_columns: tuple[int, ...] = ()
    """Per data bit (x bits, then y bits): the checks it takes part in, one bit each."""

    @property
    def bits_per_axis(self) -> int:
        return len(self.x_cells)

    @property
    def codes_per_axis(self) -> int:
        """The largest grid one code can address along each axis."""
        return 1 << self.bits_per_axis

    @property
    def data_cells(self) -> tuple[Cell, ...]:
        """Every cell that carries a bit: x bits, y bits, then check bits."""
        return (*self.x_cells, *self.y_cells, *self.check_cells)

    @property
    def bar_cells(self) -> tuple[Cell, Cell]:
        """The two cells under the orientation bar: the bottom row's last two."""
        last = self.cells_per_side - 1
        return (last, last - 1), (last, last)

    def bits(self, i: int, j: int) -> tuple[bool, ...]:
        """The data cells' colours for code (i, j), in `data_cells` order."""
        for name, value in (("i", i), ("j", j)):
            if not 0 <= value < self.codes_per_axis:
                raise ValueError(
                    f"tile index {name}={value} outside 0..{self.codes_per_axis - 1}"
                )
        n = self.bits_per_axis
        data = [bool(i >> m & 1) for m in range(n)] + [bool(j >> m & 1) for m in range(n)]
        if not self.check_cells:
            return tuple(data)
        pairs = list(zip(data, self.check_columns, strict=True))
        checks = [
            sum(bit for bit, column in pairs if column >> k & 1) % 2 == 1
            for k in range(len(self.check_cells))
        ]
        return (*data, *checks)


PAPER_CODE = TileCode(
    name="paper",
    cells_per_side=3,
    x_cells=((0, 0), (0, 1), (0, 2)),
    y_cells=((1, 0), (1, 1), (1, 2)),
)
"""The seed paper's tile (Fig. 4): 3 x 3 cells, 3 bits per axis, no check bit."""

EXTENDED_CODE = TileCode(
    name="extended",
    cells_per_side=4,
    x_cells=((0, 0), (0, 1), (0, 2), (0, 3), (2, 0)),
    y_cells=((1, 0), (1, 1), (1, 2), (1, 3), (2, 1)),
    check_cells=((2, 2), (2, 3), (3, 0), (3, 1)),
    # Distinct columns of weight >= 2 (a shortened Hamming code, distance 3): any one or two
    # flipped cells leave a check broken, so they are refused, never read as another code.
    check_columns=(0b0011, 0b0101, 0b0110, 0b1001, 0b1010,
                   0b1100, 0b0111, 0b1011, 0b1101, 0b1110),
)
"""4 x 4 cells: 5 bits per axis (32 x 32 tiles, 15.5 m at 0.5 m) and 4 check bits."""

TILE_CODES = {code.name: code for code in (PAPER_CODE, EXTENDED_CODE)}

BITS_PER_AXIS = PAPER_CODE.bits_per_axis
CODES_PER_AXIS = PAPER_CODE.codes_per_axis  # 8: the largest grid the paper's code addresses

ORIENTATION_ROW: tuple[bool, bool, bool] = (False, True, True)
"""Row 2 of every paper tile: col 0 white, cols 1-2 covered by the orientation bar."""


def encode_tile(i: int, j: int, code: TileCode = PAPER_CODE) -> TileCells:
    """The n x n cells of tile (i, j) (eq. 2 and the code's checks), the bar's cells black."""
    n = code.cells_per_side
    grid = [[False] * n for _ in range(n)]
    for (row, col), black in zip(code.data_cells, code.bits(i, j), strict=True):
        grid[row][col] = black
    for row, col in code.bar_cells:
        grid[row][col] = True
    return tuple(tuple(row) for row in grid)


def decode_cells(cells: object, code: TileCode = PAPER_CODE) -> tuple[int, int] | None:
    """Read (i, j) from n x n cells (True is black), or None unless they are a valid tile.

    `cells` must already be in the tile's own orientation; anything that is not an n x n
    grid of booleans, a wrong bar or white cell, or a broken check bit is None.
    """
    n = code.cells_per_side
    try:
        rows = [[bool(c) for c in row] for row in cells]  # type: ignore[attr-defined]
    except TypeError:
        return None
    if len(rows) != n or any(len(row) != n for row in rows):
        return None
    weights = [1 << m for m in range(code.bits_per_axis)]
    i = sum(w for w, (r, c) in zip(weights, code.x_cells, strict=True) if rows[r][c])
    j = sum(w for w, (r, c) in zip(weights, code.y_cells, strict=True) if rows[r][c])
    return (i, j) if encode_tile(i, j, code) == tuple(tuple(row) for row in rows) else None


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
    code: str = "paper"
    """The tile family: "paper" (3 x 3 cells, 8 x 8 tiles) or "extended" (4 x 4, 32 x 32)."""

    def __post_init__(self) -> None:
        require(self.code in TILE_CODES, "code", f"must be one of {sorted(TILE_CODES)}")
        limit = self.tile_code.codes_per_axis
        for name in ("tiles_x", "tiles_y"):
            count = getattr(self, name)
            require(
                1 <= count <= limit,
                name,
                f"must be in 1..{limit} ({self.tile_code.bits_per_axis} bits, code {self.code!r})",
            )
        for name in ("spacing_m", "tile_side_m", "frame_width_m", "cell_side_m", "cell_gap_m"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, name, "must be a positive length")
        n = self.tile_code.cells_per_side
        inner_m = 2 * self.frame_width_m + (n + 1) * self.cell_gap_m + n * self.cell_side_m
        require(
            math.isclose(inner_m, self.tile_side_m, rel_tol=1e-9, abs_tol=1e-12),
            "tile_side_m",
            f"must equal 2 * frame_width_m + {n + 1} * cell_gap_m + {n} * cell_side_m "
            f"({inner_m:g} m, code {self.code!r})",
        )
        require(
            self.spacing_m > self.tile_side_m,
            "spacing_m",
            "must exceed tile_side_m (tiles may not touch)",
        )

    @property
    def tile_code(self) -> TileCode:
        return TILE_CODES[self.code]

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
        middle = (self.tile_code.cells_per_side - 1) / 2
        return (col - middle) * self.cell_pitch_m, (middle - row) * self.cell_pitch_m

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
        code = self.tile_code
        cells: list[Rect] = []
        for (row, col), black in zip(code.data_cells, code.bits(i, j), strict=True):
            if black:
                u, v = self.cell_centre_m(row, col)
                cells.append((u - half_cell, v - half_cell, u + half_cell, v + half_cell))
        # The bar: the bottom row's last two cells and the gap between them, one rectangle.
        (row, first), (_, last) = code.bar_cells
        u1, v2 = self.cell_centre_m(row, first)
        u2, _ = self.cell_centre_m(row, last)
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
        return replace(
            self,
            tile_side_m=tile_side_m,
            frame_width_m=self.frame_width_m * k,
            cell_side_m=self.cell_side_m * k,
            cell_gap_m=self.cell_gap_m * k,
        )
