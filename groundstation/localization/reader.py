"""Reading a tile's code from the image, with certainty or not at all (Fig. 5, second half).

The rectified tile is sampled on a 9 x 9 grid of sites along each axis: the frame's centre
line, the white gap next to the frame, the three cells and the two gaps between them, the gap
and the frame on the far side. Each site is the mean of a cluster of five samples inside its
own region. Every site's expected colour comes from `FloorPattern.is_black_m`, the same
geometry the renderer and the printable sheet draw; only the six data cells differ between
codes, the other 75 sites (frame, gaps, gap crossings, the orientation bar and the white cell
beside it) are the same for every tile and form the structure.

The black and white references are planes fitted over the frame's sites and over the sites
that are white on every tile, so light that changes across the tile does not move them. A
cell is black below 0.5 - margin and white above 0.5 + margin on that scale (a gap around a
lower level, see `read_tiles`), and every sample of a site's cluster must lie on the same
side of its level; anything else and the tile is not read.
The orientation is then the one rotation of the four under which the structure matches: only
the gap inside the bar is black among the twelve gaps between cells, so one rotation at most
fits (a mirrored image fits none). Only then are the six data bits read (eq. 2).

Figures above are the paper's code (81 = 9 x 9 sites). The extended code's 4 x 4 cells give
11 x 11 sites, 14 data cells and 4 check bits: a reading whose checks fail is not read.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from groundstation.localization import homography
from groundstation.localization.camera import FloatArray
from groundstation.localization.grey_input import GreyImage
from groundstation.localization.pattern import FloorPattern

CLUSTER = ((0.0, 0.0), (-0.4, -0.4), (0.4, -0.4), (-0.4, 0.4), (0.4, 0.4))
"""A site's samples: its centre and four points towards its corners, as fractions of the
half-extent of the site's region along u and v."""
CLUSTER_SIZE = len(CLUSTER)


def cell_site(row: int, col: int) -> tuple[int, int]:
    """The site (row, col) of cell (row, col): cells lie on the even sites from 2."""
    return 2 + 2 * row, 2 + 2 * col


@dataclass(frozen=True)
class SiteLayout:
    """The sampling pattern of one tile in tile coordinates, and what each site should be."""

    sites: int
    """Sites along each axis: 2 n + 3 for n x n cells (9 for the paper's tile)."""
    points: FloatArray
    """(9 * 81, 2) samples, cluster-point-major: point k of every site, then point k + 1."""
    mismatch_weights: FloatArray
    """(81, 4) black sites @ it + `mismatch_offsets` = structural mismatches per rotation."""
    mismatch_offsets: FloatArray
    code_weights: FloatArray
    """(81, 8) black sites @ it = (i, j) of eq. (2) under each of the four rotations."""
    check_weights: FloatArray
    """(81, 4 * checks) black sites @ it, mod 2 = each check's parity under each rotation
    (all zero on a valid tile; no columns for the paper's code)."""
    cells: NDArray[np.intp]
    """(9,) flat site indices of the nine cells (the same set under any rotation)."""
    in_gap: NDArray[np.bool_]
    """(81,) sites on a gap's centre line (between cells, next to the frame, crossings)."""
    references: FloatArray
    """(81, 162) site values @ it = the black plane (fitted over the frame's sites) and the
    white plane (over the always-white sites), each evaluated at every site."""


def _site_positions(floor: FloorPattern) -> tuple[FloatArray, FloatArray]:
    """Centres and half-extents of the 2 n + 3 site columns along u (rows mirror them on v):
    the frame, the gap next to it, then cells and the gaps between them, gap, frame."""
    n = floor.tile_code.cells_per_side
    outer = floor.tile_side_m / 2
    frame_centre = outer - floor.frame_width_m / 2
    gap_centre = floor.white_side_m / 2 - floor.cell_gap_m / 2
    inner = floor.cell_pitch_m / 2 * (np.arange(2 * n - 1) - (n - 1))  # cells and gaps
    centres = np.concatenate([[-frame_centre, -gap_centre], inner, [gap_centre, frame_centre]])
    f, g, c = floor.frame_width_m / 2, floor.cell_gap_m / 2, floor.cell_side_m / 2
    halves = np.array([f] + [g, c] * n + [g, f])
    return centres, halves


def _plane_fit(u: FloatArray, v: FloatArray, mask: NDArray[np.bool_], scale: float) -> FloatArray:
    """Matrix (81, 81): row vector of site values @ it = the plane through the masked sites."""
    design = np.column_stack([np.ones(u.size), u.ravel() / scale, v.ravel() / scale])
    fit = np.zeros((3, u.size))
    fit[:, mask.ravel()] = np.linalg.pinv(design[mask.ravel()])  # values -> plane coefficients
    result: FloatArray = (design @ fit).T
    return result


@lru_cache(maxsize=16)
def site_layout(floor: FloorPattern) -> SiteLayout:
    """The site grid for `floor`'s tiles (9 x 9 for the paper's), from its geometry."""
    code = floor.tile_code
    centres, halves = _site_positions(floor)
    sites = centres.size
    in_gap_1d = np.arange(sites) % 2 == 1  # the odd sites lie in a white gap
    u = np.broadcast_to(centres[None, :], (sites, sites))
    v = np.broadcast_to(-centres[:, None], (sites, sites))
    # Across a gap the cluster stays on the gap's centre line (the gap is a few pixels wide);
    # along it, and in cells and the frame, it spreads over the site's region.
    spread = halves.copy()
    spread[in_gap_1d] = 0.0
    fractions = np.array(CLUSTER)  # (CLUSTER_SIZE, 2): along u, along v
    pu = u[None] + fractions[:, 0, None, None] * spread[None, None, :]
    pv = v[None] - fractions[:, 1, None, None] * spread[None, :, None]
    # Cluster-point-major: point k of every site, then point k + 1 (statistics over axis 0).
    points = np.stack([pu, pv], axis=-1).reshape(-1, 2)
    # Tile (0, 0) has every data cell white (its check bits too): the rest is structure.
    template = np.array(
        [[floor.is_black_m(0, 0, u[r, c], v[r, c]) for c in range(sites)] for r in range(sites)]
    )
    structure = np.ones((sites, sites), dtype=bool)
    for cell in code.data_cells:
        structure[cell_site(*cell)] = False
    frame = np.zeros((sites, sites), dtype=bool)
    frame[[0, -1], :] = True
    frame[:, [0, -1]] = True
    always_white = structure & ~template & ~frame
    # np.rot90(grid, k)[r, c] is the candidate's site seen at (r, c) of a tile turned k times.
    index = np.arange(sites * sites).reshape(sites, sites)
    turned = np.stack([np.rot90(index, k) for k in range(4)]).reshape(4, -1)
    expected = template[structure].astype(np.float64)  # 1 = black
    # mismatches = sum over structure of b (1 - e) + (1 - b) e = b . (1 - 2 e) + sum(e).
    mismatch_weights = np.zeros((sites * sites, 4))
    code_weights = np.zeros((sites * sites, 4, 2))
    checks = len(code.check_cells)
    check_weights = np.zeros((sites * sites, 4, checks))
    flat = [r * sites + c for r, c in (cell_site(*cell) for cell in code.data_cells)]
    bits = code.bits_per_axis
    powers = 2 ** np.arange(bits)
    for k in range(4):
        mismatch_weights[turned[k][structure.ravel()], k] = 1 - 2 * expected
        data = turned[k][flat]
        code_weights[data[:bits], k, 0] = powers  # x bits -> i (eq. 2)
        code_weights[data[bits : 2 * bits], k, 1] = powers  # y bits -> j
        for check in range(checks):
            members = [m for m, column in enumerate(code.check_columns) if column >> check & 1]
            check_weights[data[members], k, check] = 1.0
            check_weights[data[2 * bits + check], k, check] = 1.0
    every_cell = range(code.cells_per_side)
    cells = [cell_site(r, c) for r in every_cell for c in every_cell]
    scale = floor.tile_side_m / 2
    return SiteLayout(
        sites=sites,
        points=points,
        mismatch_weights=mismatch_weights,
        mismatch_offsets=np.full(4, expected.sum()),
        code_weights=code_weights.reshape(sites * sites, 8),
        check_weights=check_weights.reshape(sites * sites, 4 * checks),
        cells=np.array([r * sites + c for r, c in cells]),
        in_gap=(in_gap_1d[:, None] | in_gap_1d[None, :]).ravel(),
        references=np.concatenate(
            [_plane_fit(u, v, frame, scale), _plane_fit(u, v, always_white, scale)], axis=1
        ),
    )


@dataclass(frozen=True)
class Reading:
    """What was read from each candidate: valid ones have a code and a rotation."""

    readable: NDArray[np.bool_]
    """(N,) the candidate passed every check."""
    codes: NDArray[np.intp]
    """(N, 2) (i, j), meaningful where readable."""
    quarter_turns: NDArray[np.intp]
    """(N,) k: true tile coordinates = rotation by k * 90 deg of the candidate's."""
    margin: FloatArray
    """(N,) the smallest decision margin of the nine cells, on the 0..1 scale."""


def read_tiles(
    grey: GreyImage,
    tile_to_image: FloatArray,
    floor: FloorPattern,
    *,
    min_contrast_grey: float,
    decision_margin: float,
    gap_level: float,
    gap_margin: float,
) -> Reading:
    """Sample and decode the candidates placed by `tile_to_image` (N, 3, 3).

    Cells and frame are black below 0.5 - `decision_margin` and white above 0.5 +
    `decision_margin` on the black (0) to white (1) scale; gaps around `gap_level` by
    `gap_margin` instead, since blur greys a white gap between two black areas while the one
    black gap, inside the bar, stays as black as the bar.
    """
    n = tile_to_image.shape[0]
    if n == 0:
        nothing = np.zeros(0, dtype=np.intp)
        return Reading(np.zeros(0, dtype=bool), np.zeros((0, 2), np.intp), nothing, np.zeros(0))
    layout = site_layout(floor)
    x, y = homography.apply(tile_to_image, layout.points)
    map_x, map_y = x.astype(np.float32), y.astype(np.float32)
    if not (np.isfinite(map_x).all() and np.isfinite(map_y).all()):
        # Points at infinity sample the constant border, which no check accepts.
        for coordinate in (map_x, map_y):
            np.nan_to_num(coordinate, copy=False, nan=-1e4, posinf=-1e4, neginf=-1e4)
    samples = cv2.remap(
        grey,
        map_x,
        map_y,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    ).reshape(n, CLUSTER_SIZE, layout.sites**2)
    means = samples.sum(axis=1, dtype=np.float64) * (1.0 / CLUSTER_SIZE)  # (N, 81)
    references = means @ layout.references  # black plane then white plane, at each site
    black, white = references[:, : layout.sites**2], references[:, layout.sites**2 :]
    contrast = white - black
    level = np.where(layout.in_gap, gap_level, 0.5)
    margin_level = np.where(layout.in_gap, gap_margin, decision_margin)
    middle = black + level * contrast
    # A site is sure when its mean clears the middle by the margin and no sample of its
    # cluster lies on the other side of the middle.
    band = margin_level * contrast
    sure_black = (means < middle - band) & (samples.max(axis=1) < middle)
    sure_white = (means > middle + band) & (samples.min(axis=1) > middle)
    readable = (sure_black | sure_white).all(axis=1) & (contrast.min(axis=1) >= min_contrast_grey)
    black_sites = sure_black.astype(np.float64)
    # Structural mismatches under each of the four rotations: exactly one may be zero.
    fits = black_sites @ layout.mismatch_weights + layout.mismatch_offsets == 0
    readable &= fits.sum(axis=1) == 1
    turns = np.argmax(fits, axis=1)
    codes = np.rint(black_sites @ layout.code_weights).astype(np.intp).reshape(n, 4, 2)
    codes = codes[np.arange(n), turns]
    if layout.check_weights.size:
        parity = np.rint(black_sites @ layout.check_weights).astype(np.intp).reshape(n, 4, -1)
        readable &= (parity[np.arange(n), turns] % 2 == 0).all(axis=1)
    readable &= (codes[:, 0] < floor.tiles_x) & (codes[:, 1] < floor.tiles_y)
    cell_contrast = np.maximum(contrast[:, layout.cells], 1e-9)
    margin = (np.abs(means - middle)[:, layout.cells] / cell_contrast).min(axis=1)
    return Reading(readable=readable, codes=codes, quarter_turns=turns, margin=margin)
