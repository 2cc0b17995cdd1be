"""The printable sheet re-rendered: each tile exactly its size, its cells exactly its code."""

from __future__ import annotations

import io

import cv2
import numpy as np
import pytest
from matplotlib.figure import Figure

from groundstation.localization.pattern import FloorPattern, encode_tile
from groundstation.localization.sheet import (
    MM_PER_INCH,
    PageName,
    page_count,
    page_layout,
    sheet_figures,
)

DPI = 127.0  # 5 pixels per millimetre


def raster(figure: Figure) -> np.ndarray:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    image: np.ndarray | None = cv2.imdecode(
        np.frombuffer(buffer.getvalue(), np.uint8), cv2.IMREAD_GRAYSCALE
    )
    assert image is not None
    return image


@pytest.mark.parametrize(("page", "tile_mm"), [("a4", 200.0), ("a3", 200.0), ("letter", 150.0)])
def test_each_tile_is_its_true_size_and_code(page: PageName, tile_mm: float) -> None:
    floor = FloorPattern(tiles_x=2, tiles_y=2)
    figures = sheet_figures(floor, page, tile_mm)
    assert len(figures) == page_count(floor, page, tile_mm)
    layout = page_layout(page, tile_mm)
    px_per_mm = DPI / MM_PER_INCH
    codes = iter(floor.codes)
    for figure in figures[1:]:
        image = raster(figure)
        expected = (layout.height_mm * px_per_mm, layout.width_mm * px_per_mm)
        assert image.shape == pytest.approx(expected, abs=1.0)
        for slot in range(layout.tiles_per_page):
            code = next(codes, None)
            if code is None:
                break
            left_mm, bottom_mm = layout.tile_origin_mm(slot)
            x0 = left_mm * px_per_mm
            y0 = (layout.height_mm - bottom_mm - tile_mm) * px_per_mm
            side = tile_mm * px_per_mm
            window = image[int(y0) - 3 : int(y0 + side) + 4, int(x0) - 3 : int(x0 + side) + 4]
            rows = np.flatnonzero((window < 128).sum(axis=1) > 0.9 * side)
            cols = np.flatnonzero((window < 128).sum(axis=0) > 0.9 * side)
            # The frame's outer edges: full-width black rows and columns, `tile_mm` apart.
            assert (rows.max() - rows.min() + 1) / px_per_mm == pytest.approx(tile_mm, abs=0.3)
            assert (cols.max() - cols.min() + 1) / px_per_mm == pytest.approx(tile_mm, abs=0.3)
            top, left = rows.min(), cols.min()
            scale = tile_mm / 200.0
            for r, row_bits in enumerate(encode_tile(*code)):
                for c, black in enumerate(row_bits):
                    u_mm = 100 + (c - 1) * 50 * scale - 100 + 100 * scale  # from the left edge
                    v_mm = 100 * scale + (r - 1) * 50 * scale  # from the top edge
                    value = window[round(top + v_mm * px_per_mm), round(left + u_mm * px_per_mm)]
                    assert (value < 128) == black, (code, r, c)


def test_layouts_fit_the_page() -> None:
    pages: tuple[PageName, ...] = ("a4", "a3", "letter")
    for page in pages:
        for tile_mm in (100.0, 150.0, 200.0):
            layout = page_layout(page, tile_mm)
            assert layout.tiles_per_page >= 1
            for slot in range(layout.tiles_per_page):
                left, bottom = layout.tile_origin_mm(slot)
                assert left >= 0 and left + tile_mm <= layout.width_mm
                assert bottom >= 0 and bottom + tile_mm <= layout.height_mm
    assert page_layout("a3", 200.0).tiles_per_page == 2
    assert page_layout("a4", 100.0).tiles_per_page == 2
    assert page_layout("a3", 100.0).tiles_per_page == 6
    with pytest.raises(ValueError, match="does not fit"):
        page_layout("a4", 250.0)
