"""Localization on rendered frames: codes never wrong, poses accurate, tilt undone, bad input."""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.imaging import Imperfections, degrade
from groundstation.localization.localizer import Localizer
from groundstation.localization.render import (
    FloorShading,
    FloorTexture,
    floor_texture,
    render_camera_view,
    render_texture_view,
    tile_texture,
)
from groundstation.localization.visibility import whole_tiles_in_view
from groundstation.types import Pose
from tests.localization.frames import (
    CAMERA,
    FLOOR,
    Frame,
    is_wrong,
    make_frame,
    position_error_m,
    random_pose,
    yaw_error_rad,
)

LOCALIZER = Localizer(FLOOR, CAMERA)


def locate(frame: Frame, *, with_altitude: bool) -> Fix | None:
    return LOCALIZER.locate(
        frame.image,
        altitude_m=frame.pose.z_m if with_altitude else None,
        roll_rad=frame.pose.roll_rad,
        pitch_rad=frame.pose.pitch_rad,
    )


@pytest.mark.realtime
def test_clean_frames_read_every_whole_tile_and_never_a_wrong_code() -> None:
    rng = np.random.default_rng(20240601)
    with_tile = 0
    for k in range(500):
        frame = make_frame(random_pose(rng), rng)
        fix = locate(frame, with_altitude=k % 2 == 0)
        if frame.whole_tiles:
            with_tile += 1
            assert fix is not None, f"no fix from {frame.pose} with {frame.whole_tiles} in view"
        if fix is not None:
            assert not is_wrong(fix, frame), f"{fix} from {frame.pose}"
    assert with_tile > 400


@pytest.mark.parametrize("with_altitude", [True, False])
def test_clean_accuracy_at_nominal_altitude(with_altitude: bool) -> None:
    rng = np.random.default_rng(7)
    position_mm, yaw_deg = [], []
    for _ in range(250):
        frame = make_frame(random_pose(rng, altitude_m=(1.2, 1.2)), rng)
        fix = locate(frame, with_altitude=with_altitude)
        if frame.whole_tiles:
            assert fix is not None
            position_mm.append(1000 * position_error_m(fix, frame.pose))
            yaw_deg.append(math.degrees(yaw_error_rad(fix, frame.pose)))
    p95_mm, p95_deg = np.percentile(position_mm, 95), np.percentile(yaw_deg, 95)
    print(f"clean 1.2 m (altitude {'given' if with_altitude else 'from tiles'}): "
          f"position p50 {np.median(position_mm):.2f} p95 {p95_mm:.2f} mm, "
          f"yaw p50 {np.median(yaw_deg):.3f} p95 {p95_deg:.3f} deg")
    assert p95_mm < 10.0
    assert p95_deg < 0.5


@pytest.mark.realtime
def test_noisy_frames_never_give_a_wrong_code() -> None:
    rng = np.random.default_rng(99)
    expected = decoded = 0
    position_mm, yaw_deg = [], []
    for k in range(600):
        frame = make_frame(random_pose(rng), rng, noisy=True)
        fix = locate(frame, with_altitude=k % 2 == 0)
        expected += bool(frame.whole_tiles)
        if fix is None:
            continue
        assert not is_wrong(fix, frame), f"{fix} from {frame.pose} with {frame.effects}"
        decoded += bool(frame.whole_tiles)
        position_mm.append(1000 * position_error_m(fix, frame.pose))
        yaw_deg.append(math.degrees(yaw_error_rad(fix, frame.pose)))
    rate = decoded / expected
    print(f"noisy set: decode rate {rate:.1%} of {expected} frames with a whole tile; "
          f"position p50 {np.median(position_mm):.2f} p95 {np.percentile(position_mm, 95):.2f} "
          f"mm; yaw p50 {np.median(yaw_deg):.3f} p95 {np.percentile(yaw_deg, 95):.3f} deg")
    assert rate > 0.9
    assert np.percentile(position_mm, 95) < 20.0


@pytest.mark.parametrize("roll_deg", [10.0, -10.0])
def test_tilt_from_telemetry_is_undone(roll_deg: float) -> None:
    rng = np.random.default_rng(3)
    roll = math.radians(roll_deg)
    height = 1.2
    for yaw in (0.3, 2.0, -1.4):
        pose = Pose(1.3 + rng.uniform(-0.1, 0.1), 1.7, height, roll_rad=roll, yaw_rad=yaw)
        image = render_camera_view(pose, CAMERA, FLOOR)
        corrected = LOCALIZER.locate(image, altitude_m=height, roll_rad=roll)
        uncorrected = LOCALIZER.locate(image, altitude_m=height)
        assert corrected is not None and uncorrected is not None
        assert position_error_m(corrected, pose) < 0.005
        # Rolled right side down the camera looks to the drone's left: the level reading
        # lands h tan(roll) to the left (to the right for a negative roll).
        left = np.array([-math.sin(yaw), math.cos(yaw)])
        offset = np.array([uncorrected.x_m - pose.x_m, uncorrected.y_m - pose.y_m])
        assert float(offset @ left) == pytest.approx(height * math.tan(roll), rel=0.08)
        assert position_error_m(uncorrected, pose) == pytest.approx(
            height * math.tan(abs(roll)), rel=0.08
        )


def test_every_code_reads_in_every_orientation() -> None:
    for i, j in FLOOR.codes:
        for quarter in range(4):
            yaw = quarter * math.pi / 2 + 0.05
            x, y = FLOOR.tile_centre_m(i, j)
            pose = Pose(x + 0.05, y - 0.03, 1.0, yaw_rad=yaw)
            fix = LOCALIZER.locate(render_camera_view(pose, CAMERA, FLOOR), altitude_m=1.0)
            assert fix is not None and fix.tile == (i, j), (i, j, quarter, fix)


def test_several_tiles_in_view_are_all_used() -> None:
    pose = Pose(1.25, 1.25, 1.6, yaw_rad=0.2)
    assert len(whole_tiles_in_view(pose, CAMERA, FLOOR)) == 4
    fix = LOCALIZER.locate(render_camera_view(pose, CAMERA, FLOOR), altitude_m=1.6)
    assert fix is not None and fix.tiles_seen == 4
    assert position_error_m(fix, pose) < 0.005


def _floor_with(swapped: dict[tuple[int, int], tuple[int, int]]) -> FloorTexture:
    """The floor texture with some tiles printed with another tile's code."""
    shading = FloorShading()
    texel = 0.001
    texture = floor_texture(FLOOR, texel, shading)
    for place, code in swapped.items():
        tile = tile_texture(FLOOR, *code, texel, shading).image
        x, y = FLOOR.tile_centre_m(*place)
        col = round((x - FLOOR.tile_side_m / 2 - texture.x0_m) / texel + 0.5)
        row = round((texture.y0_m - (y + FLOOR.tile_side_m / 2)) / texel + 0.5)
        texture.image[row : row + tile.shape[0], col : col + tile.shape[1]] = tile
    return texture


def test_a_tile_inconsistent_with_the_others_is_rejected() -> None:
    pose = Pose(1.25, 1.25, 1.6, yaw_rad=0.2)  # sees (2, 2), (3, 2), (2, 3), (3, 3)
    texture = _floor_with({(3, 3): (6, 1)})
    image = render_texture_view(texture, pose, CAMERA, FloorShading().floor_grey)
    fix = LOCALIZER.locate(image, altitude_m=1.6)
    assert fix is not None and fix.tiles_seen == 3  # three agree; the misplaced one is out
    assert fix.tile != (6, 1) and position_error_m(fix, pose) < 0.005
    # Two tiles that disagree, neither with a majority: nothing is trusted.
    pose = Pose(1.25, 1.0, 1.0, yaw_rad=0.0)  # sees (2, 2) and (3, 2) only
    assert sorted(whole_tiles_in_view(pose, CAMERA, FLOOR)) == [(2, 2), (3, 2)]
    texture = _floor_with({(3, 2): (5, 5)})
    image = render_texture_view(texture, pose, CAMERA, FloorShading().floor_grey)
    assert LOCALIZER.locate(image, altitude_m=1.0) is None


def test_a_mirrored_image_gives_nothing() -> None:
    rng = np.random.default_rng(5)
    for _ in range(40):
        frame = make_frame(random_pose(rng, altitude_m=(1.0, 1.4)), rng)
        assert LOCALIZER.locate(np.ascontiguousarray(frame.image[:, ::-1])) is None


def test_tiles_on_a_floor_as_dark_as_the_ink_are_read_from_inside() -> None:
    dark = FloorShading(floor_grey=24)
    rng = np.random.default_rng(8)
    found = 0
    for _ in range(40):
        frame = make_frame(random_pose(rng, altitude_m=(1.0, 1.4)), rng, shading=dark)
        fix = locate(frame, with_altitude=True)
        if fix is not None:
            found += 1
            assert not is_wrong(fix, frame)
            assert position_error_m(fix, frame.pose) < 0.01
    assert found > 30


def test_a_camera_with_distortion() -> None:
    camera = CameraModel(fx_px=300, fy_px=302, cx_px=163, cy_px=118,
                         distortion=(-0.3, 0.1, 0.001, -0.001, -0.02))
    localizer = Localizer(FLOOR, camera)
    rng = np.random.default_rng(11)
    for _ in range(20):
        pose = random_pose(rng, altitude_m=(1.0, 1.4))
        image = render_camera_view(pose, camera, FLOOR)
        fix = localizer.locate(image, altitude_m=pose.z_m, roll_rad=pose.roll_rad,
                               pitch_rad=pose.pitch_rad)
        if fix is not None:
            assert position_error_m(fix, pose) < 0.01
            assert yaw_error_rad(fix, pose) < math.radians(0.5)


def test_a_wrong_altitude_is_refused() -> None:
    pose = Pose(1.0, 1.0, 1.2, yaw_rad=0.4)
    image = render_camera_view(pose, CAMERA, FLOOR)
    assert LOCALIZER.locate(image, altitude_m=1.25) is not None
    assert LOCALIZER.locate(image, altitude_m=2.0) is None


def test_quality_falls_with_noise() -> None:
    pose = Pose(1.0, 1.0, 1.2, yaw_rad=0.4)
    clean = render_camera_view(pose, CAMERA, FLOOR)
    noisy = degrade(clean, Imperfections(noise_sigma_grey=12, blur_sigma_px=0.8),
                    np.random.default_rng(1))
    good, poor = LOCALIZER.locate(clean, altitude_m=1.2), LOCALIZER.locate(noisy, altitude_m=1.2)
    assert good is not None and poor is not None
    assert 0.0 <= poor.quality < good.quality <= 1.0


def _frame() -> np.ndarray:
    return render_camera_view(Pose(1.0, 1.0, 1.2, yaw_rad=0.4), CAMERA, FLOOR)


@pytest.mark.parametrize(
    "image",
    [
        None,
        [],
        "image",
        np.zeros((0, 0), np.uint8),
        np.zeros((1, 1), np.uint8),
        np.zeros((240, 320), np.uint8),
        np.full((240, 320), 255, np.uint8),
        np.full((240, 320), 176, np.uint8),
        np.zeros((240, 320, 2), np.uint8),
        np.zeros((240, 320, 5), np.uint8),
        np.zeros((240, 320, 3, 1), np.uint8),
        np.full((240, 320), np.nan, np.float32),
        np.zeros((120, 160), np.uint8),
        np.zeros((240, 320), np.complex64),
        np.random.default_rng(0).integers(0, 256, (240, 320), dtype=np.uint8),
    ],
    ids=["none", "list", "str", "empty", "1x1", "black", "white", "floor", "2ch", "5ch", "4d",
         "nan", "small", "complex", "noise"],
)
def test_bad_images_give_no_fix_and_no_exception(image: object) -> None:
    assert LOCALIZER.locate(image) is None


def test_a_frame_with_a_nan_pixel_gives_no_fix() -> None:
    image = _frame().astype(np.float32)
    image[10, 10] = np.nan
    assert LOCALIZER.locate(image) is None


@pytest.mark.parametrize(
    "telemetry",
    [{"roll_rad": math.nan}, {"pitch_rad": math.inf}, {"altitude_m": -1.0},
     {"altitude_m": math.nan}, {"altitude_m": 0.0}, {"roll_rad": True}],
)
def test_bad_telemetry_gives_no_fix(telemetry: dict[str, float]) -> None:
    assert LOCALIZER.locate(_frame(), **telemetry) is None


@pytest.mark.parametrize(
    "convert",
    [
        lambda g: cv2.cvtColor(g, cv2.COLOR_GRAY2BGR),
        lambda g: cv2.cvtColor(g, cv2.COLOR_GRAY2BGRA),
        lambda g: g[:, :, None],
        lambda g: g.astype(np.float64) / 255.0,
        lambda g: g.astype(np.uint16) * 257,
        lambda g: np.asfortranarray(g),
    ],
    ids=["bgr", "bgra", "hw1", "float", "uint16", "fortran"],
)
def test_other_image_layouts_read_the_same(convert: Callable[[np.ndarray], np.ndarray]) -> None:
    grey = _frame()
    reference = LOCALIZER.locate(grey, altitude_m=1.2)
    other = LOCALIZER.locate(convert(grey), altitude_m=1.2)
    assert reference is not None and other is not None
    assert other.tile == reference.tile
    assert math.hypot(other.x_m - reference.x_m, other.y_m - reference.y_m) < 0.002


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["noise", "shapes", "tiles"]),
    dtype=st.sampled_from([np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_]),
)
def test_any_image_gives_a_fix_or_none_and_never_raises(seed: int, kind: str, dtype: type) -> None:
    rng = np.random.default_rng(seed)
    if kind == "noise":
        image = rng.integers(0, 256, (240, 320)).astype(np.uint8)
    elif kind == "shapes":
        image = np.full((240, 320), int(rng.integers(0, 256)), np.uint8)
        for _ in range(int(rng.integers(1, 30))):
            x, y = (int(v) for v in rng.integers(-40, 360, 2))
            w, h = (int(v) for v in rng.integers(1, 90, 2))
            cv2.rectangle(image, (x, y), (x + w, y + h), int(rng.integers(0, 256)), -1)
    else:
        pose = Pose(float(rng.uniform(-1, 5)), float(rng.uniform(-1, 5)),
                    float(rng.uniform(0.2, 4.0)), float(rng.uniform(-0.6, 0.6)),
                    float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-4, 4)))
        image = render_camera_view(pose, CAMERA, FLOOR)
    fix = LOCALIZER.locate(image.astype(dtype), roll_rad=float(rng.uniform(-0.3, 0.3)))
    assert fix is None or (0.0 <= fix.quality <= 1.0 and FLOOR.contains(fix.tile))


def test_an_altitude_outside_the_readable_range_gives_no_fix() -> None:
    image = render_camera_view(Pose(1.0, 1.0, 1.2), CAMERA, FLOOR)
    assert LOCALIZER.locate(image, altitude_m=1.2) is not None
    for altitude_m in (1e-18, 0.05, 50.0):
        assert LOCALIZER.locate(image, altitude_m=altitude_m) is None
