"""Pattern-based localization (paper section III): the printed floor, the camera, the reader.

    pattern.py     FloorPattern, the tile geometry and the codec of eq. (2)
    camera.py      CameraModel: intrinsics, distortion, room <-> pixel for a pose
    render.py      the floor texture and the camera's view of it (one source of truth)
    sheet.py       the printable tiles and the floor's overview
    localizer.py   Localizer.locate(image) -> Fix, with quads.py, corners.py,
                   homography.py, reader.py and pose.py as its stages
    settings.py    the [localization.*] tables and camera files
    imaging.py     a real camera's blur, light, gamma, noise and JPEG, for test frames
    visibility.py  which tiles a pose sees whole (ground truth)

Conventions and choices: docs/localization.md.
"""
