"""`groundstation patterns --out FILE.pdf|FILE.png`: the floor's tiles, for printing.

A PDF holds the layout plan, then every tile at true scale with its code, crop marks,
placement ticks and the grid spacing (docs/localization.md, "Printing and laying the floor");
a PNG is an overview of the whole floor with each tile's code. A tile size other than the
config's scales the whole tile; the config's [localization.pattern] must then say the same.
`--scenario` prints the floor a scenario flies on (configs/big_room_14m.toml: 29 x 29 tiles of
the extended code).
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import replace
from pathlib import Path

from matplotlib.backends.backend_pdf import PdfPages

from groundstation.errors import InputError
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.settings import load_localization
from groundstation.localization.sheet import (
    PAGE_SIZES_MM,
    PageName,
    overview_figure,
    page_layout,
    sheet_figures,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, metavar="FILE",
                        help="FILE.pdf (tiles to print) or FILE.png (overview)")
    parser.add_argument("--grid", metavar="IxJ", help="tiles along x and y (default: config's)")
    parser.add_argument("--tile-mm", type=float, metavar="MM",
                        help="outer tile side in mm (default: config's, 200)")
    parser.add_argument("--page", choices=sorted(PAGE_SIZES_MM), default="a4",
                        help="paper size of the PDF (default a4)")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="a config with a [localization.pattern] table")
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help="the floor a scenario flies on (its [localization.pattern] "
                        "over --config's)")


def run(args: argparse.Namespace) -> int:
    if args.scenario is not None:
        from groundstation.runtime.setup import load_setup

        floor = load_setup(args.scenario, args.config).localization.pattern
    else:
        floor = load_localization(args.config).pattern
    if args.grid is not None:
        floor = _with_grid(floor, args.grid)
    if args.tile_mm is not None:
        floor = _with_tile_mm(floor, args.tile_mm)
    suffix = args.out.suffix.lower()
    if suffix not in (".pdf", ".png"):
        raise InputError(f"--out {args.out}: the file must end in .pdf or .png")
    if not args.out.parent.is_dir():
        raise InputError(f"--out {args.out}: no such directory {args.out.parent}")
    page: PageName = args.page
    try:
        if suffix == ".pdf":
            write_pdf(args.out, floor, page)
        else:
            overview_figure(floor).savefig(args.out)
    except OSError as exc:
        raise InputError(f"--out {args.out}: cannot write: {exc.strerror or exc}") from None
    layout = page_layout(page, floor.tile_side_m * 1000)
    what = (
        f"{len(floor.codes)} tiles of {floor.tile_side_m * 1000:g} mm, "
        f"{layout.tiles_per_page} per {page} page"
        if suffix == ".pdf"
        else f"overview of {floor.tiles_x} x {floor.tiles_y} tiles"
    )
    print(f"wrote {args.out}: {what}", file=sys.stderr)
    return 0


def write_pdf(path: Path, floor: FloorPattern, page: PageName) -> None:
    """The printable sheet: the layout plan, then the tiles, true scale."""
    # The file is ours to close: on a full disk PdfPages would leave it open.
    with path.open("wb") as file, PdfPages(file) as pdf:
        for figure in sheet_figures(floor, page, floor.tile_side_m * 1000):
            pdf.savefig(figure)


def _with_grid(floor: FloorPattern, text: str) -> FloorPattern:
    match = re.fullmatch(r"(\d+)x(\d+)", text.strip().lower())
    if match is None:
        raise InputError(f"--grid {text!r}: expected IxJ, e.g. 8x8")
    tiles_x, tiles_y = int(match[1]), int(match[2])
    limit = floor.tile_code.codes_per_axis
    for count in (tiles_x, tiles_y):
        if not 1 <= count <= limit:
            raise InputError(
                f"--grid {text!r}: each count must be in 1..{limit} (code {floor.code!r})"
            )
    return replace(floor, tiles_x=tiles_x, tiles_y=tiles_y)


def _with_tile_mm(floor: FloorPattern, tile_mm: float) -> FloorPattern:
    if not 20.0 <= tile_mm < floor.spacing_m * 1000:
        raise InputError(
            f"--tile-mm {tile_mm:g}: must be at least 20 and below the grid spacing "
            f"({floor.spacing_m * 1000:g} mm)"
        )
    return floor.scaled_to(tile_mm / 1000.0)
