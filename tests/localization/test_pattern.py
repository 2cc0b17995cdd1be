"""The tile codec (eq. 2), the tile geometry, and the orientation bar's uniqueness."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.config import FieldError
from groundstation.localization.pattern import (
    CODES_PER_AXIS,
    FloorPattern,
    decode_cells,
    encode_tile,
)
from groundstation.localization.reader import site_layout
from groundstation.localization.render import FloorShading, tile_texture

ALL_CODES = [(i, j) for i in range(CODES_PER_AXIS) for j in range(CODES_PER_AXIS)]


@pytest.mark.parametrize(("i", "j"), ALL_CODES)
def test_codec_round_trip(i: int, j: int) -> None:
    cells = encode_tile(i, j)
    assert decode_cells(cells) == (i, j)
    assert cells[2] == (False, True, True)  # the bar's row


def test_paper_figure_4_tile_is_x1_y3() -> None:
    # Fig. 4: x = 1 (x0 black), y = 3 (y0 and y1 black).
    assert encode_tile(1, 3)[:2] == ((True, False, False), (True, True, False))


def test_decode_refuses_what_is_not_a_tile() -> None:
    x_row, y_row, _ = encode_tile(5, 2)
    assert decode_cells((x_row, y_row, (True, True, False))) is None  # mirrored bar
    assert decode_cells((x_row, y_row, (False, False, False))) is None  # no bar
    assert decode_cells((x_row, y_row)) is None
    assert decode_cells("not cells") is None
    assert decode_cells(((True, False), y_row, (False, True, True))) is None


@pytest.mark.parametrize(("i", "j"), [(-1, 0), (0, 8), (8, 8)])
def test_encode_refuses_codes_outside_three_bits(i: int, j: int) -> None:
    with pytest.raises(ValueError, match=r"outside 0\.\.7"):
        encode_tile(i, j)


def test_geometry_is_the_documented_one() -> None:
    floor = FloorPattern()
    assert floor.white_side_m == pytest.approx(0.160)
    assert floor.cell_pitch_m == pytest.approx(0.050)
    assert floor.cell_centre_m(0, 0) == pytest.approx((-0.05, 0.05))
    assert floor.cell_centre_m(2, 2) == pytest.approx((0.05, -0.05))
    assert floor.tile_centre_m(3, 5) == pytest.approx((1.5, 2.5))
    u0, v0, u1, v1 = floor.black_rectangles_m(0, 0)[-1]  # the bar
    assert (u1 - u0, v1 - v0) == pytest.approx((0.090, 0.040))


def test_texture_has_the_exact_black_area_of_every_code() -> None:
    floor = FloorPattern()
    print_shading = FloorShading(ink_grey=0, paper_grey=255, floor_grey=255, margin_m=0.0)
    frame_m2 = 0.2**2 - 0.16**2
    for i, j in ALL_CODES:
        texture = tile_texture(floor, i, j, 0.001, print_shading)
        assert texture.image.shape == (200, 200)
        black_cells = sum(encode_tile(i, j)[0]) + sum(encode_tile(i, j)[1])
        expected_m2 = frame_m2 + black_cells * 0.04**2 + 0.09 * 0.04
        black_m2 = float((255 - texture.image.astype(float)).sum() / 255) * 1e-6
        assert black_m2 == pytest.approx(expected_m2, rel=1e-9)


@pytest.mark.parametrize(("i", "j"), ALL_CODES)
def test_only_the_bar_gap_is_black_and_orientation_is_unique(i: int, j: int) -> None:
    floor = FloorPattern()
    layout = site_layout(floor)
    # The tile's own sites, black or white, from the geometry.
    centres = [-0.09, -0.075, -0.05, -0.025, 0.0, 0.025, 0.05, 0.075, 0.09]
    grid = np.array([[floor.is_black_m(i, j, u, -v) for u in centres] for v in centres])
    gaps = [(r, c) for r in range(2, 7) for c in range(2, 7) if (r + c) % 2 == 1]
    assert len(gaps) == 12
    assert [g for g in gaps if grid[g]] == [(6, 5)]  # inside the bar: row 2, cols 1-2
    # Under the structure, the unturned tile fits and no turn or mirror image of it does.
    flat = grid.ravel().astype(float)
    mismatches = flat @ layout.mismatch_weights + layout.mismatch_offsets
    assert mismatches[0] == 0 and (mismatches[1:] > 0).all()
    mirrored = grid[:, ::-1].ravel().astype(float)
    assert ((mirrored @ layout.mismatch_weights + layout.mismatch_offsets) > 0).all()
    codes = (flat @ layout.code_weights).reshape(4, 2)
    assert tuple(codes[0]) == (i, j)
    assert grid.shape == (layout.sites, layout.sites)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"tiles_x": 9}, "tiles_x"),
        ({"tiles_y": 0}, "tiles_y"),
        ({"cell_gap_m": 0.011}, "tile_side_m"),
        ({"spacing_m": 0.2}, "spacing_m"),
        ({"frame_width_m": float("nan")}, "frame_width_m"),
    ],
)
def test_invalid_floors_name_the_key(changes: dict[str, float], key: str) -> None:
    with pytest.raises(FieldError) as raised:
        FloorPattern(**changes)  # type: ignore[arg-type]
    assert raised.value.key == key


def test_scaled_floor_keeps_the_proportions() -> None:
    small = FloorPattern().scaled_to(0.15)
    assert small.frame_width_m == pytest.approx(0.015)
    assert small.cell_side_m == pytest.approx(0.03)
    assert small.cell_gap_m == pytest.approx(0.0075)
    assert small.spacing_m == 0.5
