"""The printable floor: tiles at true scale on pages, and an overview of the whole floor.

Each tile is the renderer's own texture (`tile_texture`, the same geometry the camera sees),
drawn unresampled so its edges fall on the texture's pixel edges, on a figure one inch of
which is 25.4 mm of paper: print at 100 % and the tile is exactly `tile_side_m`. Around it:
crop marks at the corners (cut along the frame's outer edge, or leave a paper margin), ticks
at the middle of each side on the tile's centre lines (lay them on chalk lines through the
grid points), arrows naming room +x and +y, the code, the tile's centre in the room, the grid
spacing, and a 100 mm bar to check the printer's scale. The first page is the layout plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from groundstation.localization.pattern import FloorPattern
from groundstation.localization.render import FloorShading, floor_texture, tile_texture

PageName = Literal["a4", "a3", "letter"]
PAGE_SIZES_MM: dict[str, tuple[float, float]] = {
    "a4": (210.0, 297.0),
    "a3": (297.0, 420.0),
    "letter": (215.9, 279.4),
}
MM_PER_INCH = 25.4
PRINT_SHADING = FloorShading(ink_grey=0, paper_grey=255, floor_grey=255, margin_m=0.0)
TEXELS_PER_TILE = 200
"""Texture pixels along a tile: every edge of the default geometry (multiples of A/20) lands
on a pixel edge."""
MARK_SPACE_MM = 8.0
"""Room kept on each side of a tile for its marks, when the page has it."""
MIN_MARK_MM = 3.0
"""Least room for the marks when several tiles share a page."""
LABEL_SPACE_MM = 10.0
"""Room under a tile for its label."""
PAGE_MARGIN_MM = 4.0
"""Paper edge left free (most printers cannot print closer)."""
SCALE_BAR_MM = 100.0


@dataclass(frozen=True)
class PageLayout:
    """Where the tiles go on one sheet of paper (millimetres from its lower-left corner)."""

    width_mm: float
    height_mm: float
    tile_mm: float
    columns: int
    rows: int
    mark_mm: float
    """Room each side of a tile for its marks (less than MARK_SPACE_MM on a tight page)."""

    @property
    def tiles_per_page(self) -> int:
        return self.columns * self.rows

    @property
    def slot_width_mm(self) -> float:
        return self.tile_mm + 2 * self.mark_mm

    @property
    def slot_height_mm(self) -> float:
        return self.tile_mm + 2 * self.mark_mm + LABEL_SPACE_MM

    def tile_origin_mm(self, slot: int) -> tuple[float, float]:
        """Lower-left corner of the tile in slot `slot` (row-major from the top)."""
        row, column = divmod(slot, self.columns)
        left = (self.width_mm - self.columns * self.slot_width_mm) / 2
        top = self.height_mm - (self.height_mm - self.rows * self.slot_height_mm) / 2
        return (
            left + column * self.slot_width_mm + self.mark_mm,
            top - row * self.slot_height_mm - self.mark_mm - self.tile_mm,
        )


def page_layout(page: PageName, tile_mm: float) -> PageLayout:
    """The most tiles per sheet, portrait or landscape, with marks of at least MIN_MARK_MM.

    A page too small for that still takes one tile, its marks in whatever paper is left.
    """
    short, long = PAGE_SIZES_MM[page]
    best: PageLayout | None = None
    for width, height in ((short, long), (long, short)):
        usable_w, usable_h = width - 2 * PAGE_MARGIN_MM, height - 2 * PAGE_MARGIN_MM
        columns = int(usable_w // (tile_mm + 2 * MIN_MARK_MM))
        rows = int(usable_h // (tile_mm + 2 * MIN_MARK_MM + LABEL_SPACE_MM))
        if columns * rows == 0:
            continue
        mark = min(
            MARK_SPACE_MM,
            (usable_w / columns - tile_mm) / 2,
            (usable_h / rows - tile_mm - LABEL_SPACE_MM) / 2,
        )
        candidate = PageLayout(width, height, tile_mm, columns, rows, mark)
        if best is None or candidate.tiles_per_page > best.tiles_per_page:
            best = candidate
    if best is not None:
        return best
    width, height = short, long
    spare = min(width - tile_mm, height - tile_mm - LABEL_SPACE_MM) / 2
    if spare < 0:
        raise ValueError(f"a {tile_mm:g} mm tile does not fit on a {page} page")
    return PageLayout(width, height, tile_mm, 1, 1, min(MARK_SPACE_MM, spare))


def page_count(floor: FloorPattern, page: PageName, tile_mm: float) -> int:
    """Pages of the printable sheet: the layout plan, then the tiles."""
    per_page = page_layout(page, tile_mm).tiles_per_page
    return 1 + math.ceil(len(floor.codes) / per_page)


def sheet_figures(floor: FloorPattern, page: PageName, tile_mm: float) -> list[Figure]:
    """The pages of the printable sheet as figures at true size (1 figure inch = 25.4 mm)."""
    layout = page_layout(page, tile_mm)
    printed = floor.scaled_to(tile_mm / 1000.0)
    figures = [_plan_page(printed, layout)]
    codes = printed.codes
    per_page = layout.tiles_per_page
    for start in range(0, len(codes), per_page):
        figure = _blank_page(layout)
        for slot, (i, j) in enumerate(codes[start : start + per_page]):
            _draw_tile(figure, printed, layout, slot, i, j)
        _page_note(figure, printed, layout, start // per_page + 2)
        figures.append(figure)
    return figures


def overview_figure(floor: FloorPattern, dpi: float = 150.0) -> Figure:
    """The whole floor seen from above, each tile labelled, axes in room metres."""
    texture = floor_texture(floor, 0.004, FloorShading(margin_m=0.15))
    rows, cols = texture.image.shape
    x0 = texture.x0_m - texture.texel_m / 2
    y_top = texture.y0_m + texture.texel_m / 2
    extent = (x0, x0 + cols * texture.texel_m, y_top - rows * texture.texel_m, y_top)
    figure = Figure(figsize=(8.0, 8.0 * rows / cols + 0.6), dpi=dpi)
    axes = figure.add_axes((0.08, 0.06, 0.88, 0.88))
    axes.imshow(texture.image, cmap="gray", vmin=0, vmax=255, extent=extent,
                interpolation="antialiased")
    for i, j in floor.codes:
        x, y = floor.tile_centre_m(i, j)
        axes.annotate(f"({i},{j})", (x, y - 0.6 * floor.tile_side_m), ha="center", va="top",
                      fontsize=6, color="navy")
    axes.set_xlabel("room x [m]")
    axes.set_ylabel("room y [m]")
    axes.set_title(
        f"floor: {floor.tiles_x} x {floor.tiles_y} tiles of {floor.tile_side_m * 1000:g} mm, "
        f"{floor.spacing_m:g} m apart; origin at the centre of tile (0,0)",
        fontsize=9,
    )
    return figure


def _blank_page(layout: PageLayout) -> Figure:
    return Figure(figsize=(layout.width_mm / MM_PER_INCH, layout.height_mm / MM_PER_INCH))


def _mm_axes(figure: Figure, layout: PageLayout) -> Axes:
    """Axes over the whole page, in millimetres from the lower-left corner."""
    axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axes.set_xlim(0, layout.width_mm)
    axes.set_ylim(0, layout.height_mm)
    axes.set_axis_off()
    return axes


def _draw_tile(
    figure: Figure, floor: FloorPattern, layout: PageLayout, slot: int, i: int, j: int
) -> None:
    side = floor.tile_side_m * 1000.0
    left, bottom = layout.tile_origin_mm(slot)
    # The tile itself: its texture on axes exactly its size, unresampled.
    texture = tile_texture(floor, i, j, floor.tile_side_m / TEXELS_PER_TILE, PRINT_SHADING)
    axes = figure.add_axes(
        (left / layout.width_mm, bottom / layout.height_mm,
         side / layout.width_mm, side / layout.height_mm)
    )
    axes.imshow(texture.image, cmap="gray", vmin=0, vmax=255, extent=(0, 1, 0, 1),
                interpolation="none", aspect="auto")
    axes.set_axis_off()
    marks = _mm_axes(figure, layout)
    mark = layout.mark_mm
    gap = min(1.0, mark / 4)
    if mark > 2 * gap:
        for x in (left, left + side):
            for y in (bottom, bottom + side):
                out_x = -1 if x == left else 1
                out_y = -1 if y == bottom else 1
                # Crop marks: the frame's edges continued outwards, a little off the corner.
                marks.plot([x + out_x * gap, x + out_x * mark], [y, y], "k-", linewidth=0.3)
                marks.plot([x, x], [y + out_y * gap, y + out_y * mark], "k-", linewidth=0.3)
        middle_x, middle_y = left + side / 2, bottom + side / 2
        # Placement ticks on the tile's centre lines (through the tile's centre).
        for x0, y0, x1, y1 in (
            (middle_x, bottom - gap, middle_x, bottom - mark),
            (middle_x, bottom + side + gap, middle_x, bottom + side + mark),
            (left - gap, middle_y, left - mark, middle_y),
            (left + side + gap, middle_y, left + side + mark, middle_y),
        ):
            marks.plot([x0, x1], [y0, y1], color="black", linewidth=0.6)
    x_m, y_m = floor.tile_centre_m(i, j)
    marks.text(left + side / 2, bottom - mark - 1.0,
               f"tile ({i}, {j})   centre at x = {x_m:.2f} m, y = {y_m:.2f} m",
               ha="center", va="top", fontsize=8)
    marks.text(left + side / 2, bottom - mark - 5.5,
               "top edge towards room +y, right edge towards room +x",
               ha="center", va="top", fontsize=6)


def _page_note(figure: Figure, floor: FloorPattern, layout: PageLayout, number: int) -> None:
    axes = _mm_axes(figure, layout)
    note = (
        f"page {number}: print at 100 % (no scaling); tile side {floor.tile_side_m * 1000:g} mm, "
        f"grid spacing {floor.spacing_m * 1000:g} mm between tile centres"
    )
    axes.text(PAGE_MARGIN_MM, PAGE_MARGIN_MM + 1.5, note, fontsize=5, va="bottom")


def _code_text(floor: FloorPattern) -> str:
    code = floor.tile_code
    n = code.cells_per_side
    checks = f" + {len(code.check_cells)} check bits" if code.check_cells else ""
    return f"{code.name!r}: {n} x {n} cells, {code.bits_per_axis} bits per axis{checks}"


def _plan_page(floor: FloorPattern, layout: PageLayout) -> Figure:
    figure = _blank_page(layout)
    axes = _mm_axes(figure, layout)
    width, height = layout.width_mm, layout.height_mm
    lines = [
        "Ground-pattern floor: layout plan",
        "",
        f"{floor.tiles_x} x {floor.tiles_y} tiles, outer side {floor.tile_side_m * 1000:g} mm, "
        f"centres {floor.spacing_m * 1000:g} mm apart.",
        f"Tile code {_code_text(floor)}.",
        "Room origin: the centre of tile (0, 0). Tile (i, j) has its centre at",
        f"x = i x {floor.spacing_m:g} m, y = j x {floor.spacing_m:g} m.",
        "1. Print every page at 100 % and check the 100 mm bar below.",
        "2. Chalk lines along x and y through the grid points, "
        f"{floor.spacing_m * 1000:g} mm apart.",
        "3. Lay each tile with its four centre ticks on the two lines through its centre,",
        "   top edge (label above) towards room +y, right edge towards room +x.",
        "4. Cut along the crop marks, or keep a white paper margin around the frame.",
    ]
    for k, text in enumerate(lines):
        axes.text(PAGE_MARGIN_MM + 6, height - PAGE_MARGIN_MM - 8 - 6 * k, text,
                  fontsize=11 if k == 0 else 8, va="top")
    bar_y = height - PAGE_MARGIN_MM - 8 - 6 * len(lines) - 6
    axes.plot([PAGE_MARGIN_MM + 6, PAGE_MARGIN_MM + 6 + SCALE_BAR_MM], [bar_y, bar_y],
              color="black", linewidth=1.0)
    axes.text(PAGE_MARGIN_MM + 6 + SCALE_BAR_MM + 3, bar_y, f"{SCALE_BAR_MM:g} mm",
              fontsize=8, va="center")
    # A small map of the floor: the tiles' codes where they go.
    map_top = bar_y - 10
    map_size = min(width - 2 * PAGE_MARGIN_MM - 12, map_top - PAGE_MARGIN_MM - 10)
    x_min, y_min, x_max, y_max = floor.extent_m()
    scale = map_size / max(x_max - x_min, y_max - y_min)
    origin_x = PAGE_MARGIN_MM + 6 - x_min * scale
    origin_y = map_top - map_size - y_min * scale
    half = floor.tile_side_m / 2 * scale
    for i, j in floor.codes:
        x, y = floor.tile_centre_m(i, j)
        cx, cy = origin_x + x * scale, origin_y + y * scale
        axes.add_patch(
            Rectangle((cx - half, cy - half), 2 * half, 2 * half, fill=False, linewidth=0.4)
        )
        axes.text(cx, cy, f"{i},{j}", ha="center", va="center", fontsize=4.5)
    arrow = 0.6 * floor.spacing_m * scale
    below = origin_y - 2 * half
    for dx, dy, label in ((arrow, 0.0, "+x"), (0.0, arrow, "+y")):
        start = (origin_x - 2 * half, below)
        end = (start[0] + dx, start[1] + dy)
        axes.annotate("", end, start, arrowprops={"arrowstyle": "->", "linewidth": 0.6})
        axes.text(end[0] + 1, end[1] + 1, label, fontsize=6)
    return figure
