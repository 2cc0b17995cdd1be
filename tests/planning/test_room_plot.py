"""The room figure: object API only, the right size and layers."""

from __future__ import annotations

import io
import subprocess
import sys

import cv2
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from groundstation.plots.room import PathLayer, draw_room, room_figure
from groundstation.scenario import load_scenario
from tests.support.paths import CONFIGS


def test_figure_has_the_asked_size_and_every_layer() -> None:
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    figure = room_figure(scenario, size_px=(640, 480), sensed={3},
                         paths=[PathLayer([(0.5, 0.5), (3.0, 3.0)], "designed", "path"),
                                PathLayer([(0.5, 0.5), (2.9, 3.1)], "flown", "flown"),
                                PathLayer([(0.5, 0.5), (2.8, 3.0)], "truth", "truth")],
                         replan_points=[(1.0, 1.0)], title="probe")
    assert isinstance(figure.canvas, FigureCanvasAgg)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    pixels = cv2.imdecode(np.frombuffer(buffer.getvalue(), np.uint8), cv2.IMREAD_COLOR)
    assert pixels is not None and pixels.shape == (480, 640, 3)
    ax = figure.axes[0]
    assert ax.get_title() == "probe"
    legend = ax.get_legend()
    assert legend is not None
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels == ["path", "flown", "truth", "re-plan", "start", "goal"]


def test_draw_room_works_on_a_callers_axes() -> None:
    scenario = load_scenario(CONFIGS / "u_trap.toml")
    figure = room_figure(scenario)
    before = len(figure.axes[0].patches)
    draw_room(figure.axes[0], scenario)
    assert len(figure.axes[0].patches) == 2 * before


@pytest.mark.realtime
def test_plotting_never_loads_pyplot() -> None:
    code = ("import sys; from groundstation.plots.room import room_figure; "
            "from groundstation.scenario import load_scenario; "
            f"room_figure(load_scenario({str(CONFIGS / 'doorway.toml')!r})).savefig('/dev/null', "
            "format='png'); "
            "print('matplotlib.pyplot' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.strip() == "False"
