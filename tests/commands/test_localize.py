"""`groundstation localize` and `groundstation patterns` through the real command line."""

from __future__ import annotations

import json
import math
import re
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundstation.cli import main
from groundstation.localization.render import render_camera_view
from groundstation.types import Pose
from tests.localization.frames import CAMERA, FLOOR

JSON_KEYS = ["found", "tile", "x_m", "y_m", "yaw_rad", "altitude_m", "quality", "tiles_seen",
             "tiles_read"]
POSE = Pose(1.3, 2.2, 1.1, roll_rad=0.05, pitch_rad=-0.04, yaw_rad=0.5)


@pytest.fixture
def frame_png(tmp_path: Path) -> Path:
    path = tmp_path / "frame.png"
    assert cv2.imwrite(str(path), render_camera_view(POSE, CAMERA, FLOOR))
    return path


def localize(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["localize", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_localize_prints_the_pose_as_json(
    frame_png: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = localize(capsys, str(frame_png), "--roll-rad", "0.05", "--pitch-rad",
                            "-0.04", "--altitude-m", "1.1", "--json")
    assert code == 0
    result = json.loads(out)
    assert list(result) == JSON_KEYS
    assert result["found"] is True and result["tile"] in ([2, 4], [3, 4], [2, 5], [3, 5])
    assert math.hypot(result["x_m"] - POSE.x_m, result["y_m"] - POSE.y_m) < 0.005
    assert abs(result["yaw_rad"] - POSE.yaw_rad) < 0.005
    assert result["altitude_m"] == 1.1 and 0 < result["quality"] <= 1
    assert result["tiles_seen"] == len(result["tiles_read"]) >= 1
    assert result["tiles_read"][0] == result["tile"]  # the nearest first


def test_localize_reads_jpeg_and_colour(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "frame.jpg"
    colour = cv2.cvtColor(render_camera_view(POSE, CAMERA, FLOOR), cv2.COLOR_GRAY2BGR)
    assert cv2.imwrite(str(path), colour, [cv2.IMWRITE_JPEG_QUALITY, 80])
    code, out, _ = localize(capsys, str(path), "--roll-rad", "0.05", "--pitch-rad", "-0.04",
                            "--json")
    assert code == 0 and json.loads(out)["found"] is True


def test_localize_without_json_is_one_readable_line(
    frame_png: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = localize(capsys, str(frame_png))
    assert code == 0 and re.match(r".*frame\.png: tile \(\d, \d\), x 1\.\d+ m", out)


@pytest.mark.parametrize("fill", [0, 255, 176])
def test_no_tile_is_found_false(
    fill: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "blank.png"
    cv2.imwrite(str(path), np.full((240, 320), fill, np.uint8))
    code, out, _ = localize(capsys, str(path), "--json")
    assert code == 0
    assert json.loads(out) == dict.fromkeys(JSON_KEYS) | {"found": False, "tiles_seen": 0,
                                                             "tiles_read": []}


def _bad_files(tmp_path: Path, frame_png: Path) -> dict[str, Path]:
    data = frame_png.read_bytes()
    ok, jpeg = cv2.imencode(".jpg", render_camera_view(POSE, CAMERA, FLOOR))
    assert ok
    files = {
        "truncated png": data[: len(data) // 2],
        "truncated jpeg": jpeg.tobytes()[: len(jpeg) // 2],
        "corrupt": b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4,
        "text": b"not an image at all\n",
        "empty": b"",
    }
    paths = {}
    for name, content in files.items():
        path = tmp_path / (name.replace(" ", "_") + ".png")
        path.write_bytes(content)
        paths[name] = path
    return paths


def test_unreadable_images_are_errors_naming_the_file(
    tmp_path: Path, frame_png: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, path in _bad_files(tmp_path, frame_png).items():
        code, out, err = localize(capsys, str(path), "--json")
        assert code == 2, name
        assert out == ""
        assert err.startswith("groundstation localize: error: ") and str(path) in err, name
    code, _, err = localize(capsys, str(tmp_path / "missing.png"))
    assert code == 2 and "missing.png: cannot read" in err


def test_an_image_of_another_size_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.zeros((480, 640), np.uint8))
    code, _, err = localize(capsys, str(big))
    assert code == 2 and "640 x 480 px but the camera is 320 x 240 px" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--altitude-m", "-1"], "--altitude-m must be positive"),
        (["--roll-rad", "nan"], "--roll-rad must be a finite number"),
    ],
)
def test_bad_telemetry_arguments(
    frame_png: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, _, err = localize(capsys, str(frame_png), *args)
    assert code == 2 and message in err


def test_camera_file(frame_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    repo_camera = Path(__file__).resolve().parents[2] / "configs/cameras/ardrone2_bottom.toml"
    code, out, _ = localize(capsys, str(frame_png), "--camera", str(repo_camera), "--json",
                            "--roll-rad", "0.05", "--pitch-rad", "-0.04")
    assert code == 0 and json.loads(out)["found"] is True
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[camera]\nfx_px = -3\n")
    code, _, err = localize(capsys, str(frame_png), "--camera", str(wrong))
    assert code == 2 and "wrong.toml: [camera] fx_px: must be positive" in err
    typo = tmp_path / "typo.toml"
    typo.write_text("[camera]\nfocal = 3\n")
    code, _, err = localize(capsys, str(frame_png), "--camera", str(typo))
    assert code == 2 and "unknown key 'focal'" in err


def _pdf_pages(data: bytes) -> int:
    counts = re.findall(rb"/Type /Pages\b.*?/Count (\d+)", data, re.S)
    assert len(counts) == 1
    return int(counts[0])


def _image_placements_mm(data: bytes) -> list[tuple[float, float]]:
    """Width and height (mm) at which each page draws its images, from the content streams."""
    sizes = []
    for stream in re.findall(rb"stream\r?\n(.*?)\r?\nendstream", data, re.S):
        try:
            content = zlib.decompress(stream)
        except zlib.error:
            continue
        number = rb"(-?[\d.]+)\s+"
        pattern = number * 6 + rb"cm\s*/I\d+ Do"
        for match in re.finditer(pattern, content):
            a, _, _, d = (float(v) for v in match.groups()[:4])
            sizes.append((abs(a) * 25.4 / 72, abs(d) * 25.4 / 72))
    return sizes


@pytest.mark.realtime
@pytest.mark.parametrize(
    ("page", "tile_mm", "grid", "pages", "size_pt"),
    [
        ("a4", "200", "8x8", 65, (595.276, 841.890)),
        ("a3", "200", "8x8", 33, (1190.551, 841.890)),
        ("letter", "120", "3x2", 4, (792.0, 612.0)),  # two tiles side by side, landscape
    ],
)
def test_patterns_pdf_is_true_scale(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    page: str,
    tile_mm: str,
    grid: str,
    pages: int,
    size_pt: tuple[float, float],
) -> None:
    out = tmp_path / "floor.pdf"
    assert main(["patterns", "--out", str(out), "--page", page, "--tile-mm", tile_mm,
                 "--grid", grid]) == 0
    data = out.read_bytes()
    assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    assert _pdf_pages(data) == pages
    boxes = re.findall(rb"/MediaBox \[ 0 0 ([\d.]+) ([\d.]+) \]", data)
    assert {(round(float(w), 3), round(float(h), 3)) for w, h in boxes} == {size_pt}
    tiles_x, tiles_y = (int(n) for n in grid.split("x"))
    placements = _image_placements_mm(data)
    assert len(placements) == tiles_x * tiles_y
    for width_mm, height_mm in placements:
        assert width_mm == pytest.approx(float(tile_mm), abs=1e-6)
        assert height_mm == pytest.approx(float(tile_mm), abs=1e-6)
    # Every tile image is embedded unresampled, one texel per millimetre of a 200 mm tile.
    images = re.findall(rb"/Subtype /Image /Width (\d+) /Height (\d+)", data)
    assert images and all(w == h == b"200" for w, h in images)
    assert "per" in capsys.readouterr().err


def test_patterns_png_is_an_overview(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "floor.png"
    assert main(["patterns", "--out", str(out), "--grid", "4x3"]) == 0
    image = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert image is not None and image.shape[0] > 400 and image.shape[1] > 400
    assert (image < 60).mean() > 0.01  # the tiles' black ink is there


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "x.svg"], "must end in .pdf or .png"),
        (["--out", "x.pdf", "--grid", "9x2"], "each count must be in 1..8"),
        (["--out", "x.pdf", "--grid", "eight"], "expected IxJ"),
        (["--out", "x.pdf", "--tile-mm", "600"], "below the grid spacing"),
        (["--out", "no/such/dir/x.pdf"], "no such directory"),
    ],
)
def test_patterns_bad_arguments(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["patterns", *args]) == 2
    assert message in capsys.readouterr().err
