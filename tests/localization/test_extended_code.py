"""The extended floor code: 5 bits per axis and 4 check bits in 4 x 4 cells (issue 18).

A single covered or misread cell never yields a wrong position: the codewords are at least
three cells apart, the orientation at least two structural sites, and covering or flipping
any one cell of a rendered tile, in every frame, gives the true pose or nothing.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundstation.cli import main
from groundstation.config import build, read_toml
from groundstation.errors import ConfigError
from groundstation.localization.localizer import Localizer
from groundstation.localization.pattern import (
    EXTENDED_CODE,
    FloorPattern,
    decode_cells,
    encode_tile,
)
from groundstation.localization.reader import site_layout
from groundstation.localization.render import (
    FloorShading,
    floor_texture,
    render_camera_view,
    render_texture_view,
    tile_texture,
)
from groundstation.localization.sheet import sheet_figures
from groundstation.localization.visibility import whole_tiles_in_view
from groundstation.types import Pose
from tests.localization.frames import CAMERA, MAX_TILT_RAD, position_error_m, yaw_error_rad
from tests.support.paths import CONFIGS

BIG_FLOOR = build(
    FloorPattern,
    read_toml(CONFIGS / "big_room_14m.toml")["localization"]["pattern"],
    source="big_room_14m.toml",
    where="localization.pattern",
)
ALL_CODES = [(i, j) for i in range(32) for j in range(32)]
SHADE = FloorShading()


def test_big_room_floor_is_the_extended_code_over_14_m() -> None:
    assert BIG_FLOOR.code == "extended"
    assert (BIG_FLOOR.tiles_x, BIG_FLOOR.tiles_y) == (29, 29)
    assert BIG_FLOOR.tile_centre_m(28, 28) == pytest.approx((14.0, 14.0))
    assert BIG_FLOOR.tile_side_m == pytest.approx(0.2)  # the paper's tile: same sheets


def test_every_code_round_trips_and_codewords_are_three_cells_apart() -> None:
    grids = np.array([encode_tile(i, j, EXTENDED_CODE) for i, j in ALL_CODES]).reshape(-1, 16)
    assert all(decode_cells(encode_tile(i, j, EXTENDED_CODE), EXTENDED_CODE) == (i, j)
               for i, j in ALL_CODES)
    distances = (grids[:, None, :] != grids[None, :, :]).sum(axis=2)
    np.fill_diagonal(distances, 99)
    assert distances.min() == 3


@pytest.mark.parametrize(("i", "j"), [(0, 0), (28, 28), (21, 13), (5, 28), (28, 0)])
def test_texture_has_the_exact_black_area_of_the_code(i: int, j: int) -> None:
    print_shading = FloorShading(ink_grey=0, paper_grey=255, floor_grey=255, margin_m=0.0)
    texture = tile_texture(BIG_FLOOR, i, j, 0.001, print_shading)
    black_cells = sum(map(sum, encode_tile(i, j, EXTENDED_CODE))) - 2  # the bar's two cells
    bar_m2 = (2 * 0.03 + 0.008) * 0.03
    expected_m2 = 0.2**2 - 0.16**2 + black_cells * 0.03**2 + bar_m2
    black_m2 = float((255 - texture.image.astype(float)).sum() / 255) * 1e-6
    assert black_m2 == pytest.approx(expected_m2, rel=1e-9)


@pytest.mark.realtime
def test_patterns_prints_the_big_room_floor_and_its_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = str(CONFIGS / "big_room_14m.toml")
    assert main(["patterns", "--scenario", scenario, "--out", str(tmp_path / "floor.png")]) == 0
    assert "overview of 29 x 29 tiles" in capsys.readouterr().err
    plan = sheet_figures(replace(BIG_FLOOR, tiles_x=2, tiles_y=1), "a4", 200.0)[0]
    texts = [t.get_text() for axes in plan.axes for t in axes.texts]
    assert "Tile code 'extended': 4 x 4 cells, 5 bits per axis + 4 check bits." in texts


@pytest.mark.parametrize(("i", "j"), [(0, 0), (31, 31), (21, 13), (5, 28), (28, 0)])
def test_one_or_two_flipped_cells_are_never_a_code(i: int, j: int) -> None:
    cells = [list(row) for row in encode_tile(i, j, EXTENDED_CODE)]
    positions = [(r, c) for r in range(4) for c in range(4)]
    for flips in itertools.chain(
        itertools.combinations(positions, 1), itertools.combinations(positions, 2)
    ):
        changed = [row.copy() for row in cells]
        for r, c in flips:
            changed[r][c] = not changed[r][c]
        assert decode_cells(changed, EXTENDED_CODE) is None, flips


@pytest.mark.parametrize(("i", "j"), [(0, 0), (31, 31), (21, 13), (10, 27), (1, 16)])
def test_orientation_is_unique_by_two_sites_and_checks_hold(i: int, j: int) -> None:
    layout = site_layout(BIG_FLOOR)
    sites = layout.sites
    assert sites == 11
    # Site centres along u for 4 x 4 cells of 30 mm, 8 mm gaps, a 20 mm frame.
    centres = [-0.09, -0.076, -0.057, -0.038, -0.019, 0.0, 0.019, 0.038, 0.057, 0.076, 0.09]
    grid = np.array([[BIG_FLOOR.is_black_m(i, j, u, -v) for u in centres] for v in centres])
    flat = grid.ravel().astype(float)
    mismatches = flat @ layout.mismatch_weights + layout.mismatch_offsets
    # One flipped structural site cannot make another turn fit: every other turn is >= 2 off.
    assert mismatches[0] == 0 and (mismatches[1:] >= 2).all()
    mirrored = grid[:, ::-1].ravel().astype(float)
    assert ((mirrored @ layout.mismatch_weights + layout.mismatch_offsets) > 0).all()
    assert tuple((flat @ layout.code_weights).reshape(4, 2)[0]) == (i, j)
    parity = np.rint(flat @ layout.check_weights).astype(int).reshape(4, -1)[0] % 2
    assert not parity.any()


def _covered(image: np.ndarray, pose: Pose, tile: tuple[int, int], cell: tuple[int, int],
             grey: float, grow_m: float) -> np.ndarray:
    """`image` with the floor square of `cell` of `tile` (grown by `grow_m`) painted `grey`."""
    cx, cy = BIG_FLOOR.tile_centre_m(*tile)
    u, v = BIG_FLOOR.cell_centre_m(*cell)
    h = BIG_FLOOR.cell_side_m / 2 + grow_m
    square = [(-h, -h), (h, -h), (h, h), (-h, h)]
    corners = np.array([[cx + u + du, cy + v + dv, 0.0] for du, dv in square])
    pixels = CAMERA.project(corners, pose)
    mask = np.zeros(image.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.rint(pixels * 16).astype(np.int32), 255, cv2.LINE_AA, 4)
    alpha = mask / 255.0
    return np.rint(image * (1 - alpha) + grey * alpha).astype(np.uint8)


def test_a_covered_or_flipped_cell_in_a_rendered_frame_never_yields_a_wrong_position() -> None:
    localizer = Localizer(BIG_FLOOR, CAMERA)
    rng = np.random.default_rng(18)
    gap = BIG_FLOOR.cell_gap_m
    refused = tried = 0
    for _ in range(6):
        pose = Pose(x_m=float(rng.uniform(0, 14)), y_m=float(rng.uniform(0, 14)), z_m=1.2,
                    roll_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
                    pitch_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
                    yaw_rad=float(rng.uniform(-math.pi, math.pi)))
        image = render_camera_view(pose, CAMERA, BIG_FLOOR)
        tilt = {"altitude_m": pose.z_m, "roll_rad": pose.roll_rad, "pitch_rad": pose.pitch_rad}
        clean = localizer.locate(image, **tilt)
        assert clean is not None and position_error_m(clean, pose) < 0.01
        for tile in whole_tiles_in_view(pose, CAMERA, BIG_FLOOR):
            for cell in itertools.product(range(4), range(4)):
                black = BIG_FLOOR.is_black_m(*tile, *BIG_FLOOR.cell_centre_m(*cell))
                covers = (
                    (SHADE.paper_grey if black else SHADE.ink_grey, 0.0),  # the cell flipped
                    (SHADE.paper_grey, gap / 2),  # white paper over it, up to the gaps' middle
                    (SHADE.ink_grey, gap / 2),  # black tape over it
                    (128.0, 0.0),  # something grey
                )
                for grey, grow_m in covers:
                    fix = localizer.locate(_covered(image, pose, tile, cell, grey, grow_m), **tilt)
                    tried += 1
                    if fix is None or fix.tiles_seen < clean.tiles_seen:
                        refused += 1
                    if fix is not None:
                        assert position_error_m(fix, pose) < 0.05, (pose, tile, cell, grey)
                        assert yaw_error_rad(fix, pose) < 0.05, (pose, tile, cell, grey)
    assert tried > 300
    assert refused > tried / 2  # the covered tile itself is refused, not read as another


def test_a_large_floor_renders_from_windows_that_match_the_whole_texture() -> None:
    # 10 x 10 extended tiles: 4.8 m with its margin, wider than one 4.1 m window at 1 mm.
    floor = FloorPattern(code="extended", tiles_x=10, tiles_y=10, cell_side_m=0.03,
                         cell_gap_m=0.008)
    whole = floor_texture(floor, SHADE.finest_texel_m, SHADE)
    for x_m, y_m in ((0.3, 0.4), (2.2, 4.4), (4.5, 1.1)):
        pose = Pose(x_m=x_m, y_m=y_m, z_m=1.1, roll_rad=0.1, pitch_rad=-0.05, yaw_rad=0.7)
        windowed = render_camera_view(pose, CAMERA, floor).astype(int)
        from_whole = render_texture_view(whole, pose, CAMERA, SHADE.floor_grey)
        # The same texel grid: only the warp's rounding differs (a grey level at most).
        assert np.abs(windowed - from_whole).max() <= 1


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"code": "extended"}, r"5 \* cell_gap_m \+ 4 \* cell_side_m"),  # paper sizes kept
        ({"code": "extended", "tiles_x": 33, "cell_side_m": 0.03, "cell_gap_m": 0.008},
         r"1\.\.32"),
        ({"tiles_x": 9}, r"1\.\.8 \(3 bits"),
        ({"code": "hamming"}, "must be one of"),
    ],
)
def test_pattern_config_says_what_is_wrong(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build(FloorPattern, changes, source="test", where="localization.pattern")
