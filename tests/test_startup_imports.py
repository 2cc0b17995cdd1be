"""Start-up stays light: `groundstation --help` imports none of the heavy libraries.

Each case runs in a fresh interpreter (the real console script, or `python -m groundstation`)
and prints the names in `sys.modules` as it exits, so the test asserts on what was imported,
not on a time that varies with the machine. A command imports what it uses when it runs:
python-control where margins are computed, matplotlib where something is drawn, cv2 where
images are handled, zenoh where the bus opens, the emulator where it flies.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("control", "scipy", "matplotlib", "cv2", "zenoh", "sim_bridge")
CONSOLE_SCRIPT = Path(sys.executable).with_name("groundstation")

# Runs `target` as __main__ with `argv`, then prints the top-level names of sys.modules.
PROBE = """
import atexit, runpy, sys
atexit.register(lambda: print(*sorted({m.split('.')[0] for m in sys.modules}), file=sys.stderr))
kind, target, *argv = sys.argv[1:]
sys.argv = [target, *argv]
run = runpy.run_path if kind == "path" else runpy.run_module
run(target, run_name="__main__")
"""


def _imported(kind: str, target: str, *argv: str, says: str = "usage: groundstation",
              ) -> set[str]:
    done = subprocess.run([sys.executable, "-c", PROBE, kind, target, *argv],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert says in done.stdout
    return set(done.stderr.splitlines()[-1].split())  # after a flight's status lines


@pytest.mark.parametrize(("kind", "target"), [("path", str(CONSOLE_SCRIPT)),
                                               ("module", "groundstation")],
                         ids=["groundstation", "python -m groundstation"])
def test_help_imports_no_heavy_library(kind: str, target: str) -> None:
    if kind == "path" and not CONSOLE_SCRIPT.is_file():
        pytest.skip(f"no console script beside {sys.executable}")
    imported = _imported(kind, target, "--help")
    assert "groundstation" in imported
    assert imported.isdisjoint(HEAVY), sorted(imported & set(HEAVY))


def test_fly_help_imports_neither_plots_nor_bus_nor_emulator() -> None:
    imported = _imported("module", "groundstation", "fly", "--help")
    assert imported.isdisjoint({"control", "matplotlib", "zenoh", "sim_bridge"}), (
        sorted(imported & set(HEAVY)))


def test_a_lockstep_flight_imports_no_http_library(tmp_path: Path) -> None:
    # aiohttp is the real-time camera's (the MJPEG reader and server): about 0.3 s of a
    # `fly --fast` start-up that a lockstep flight, with no sockets, does not need.
    imported = _imported("module", "groundstation", "fly", "--fast", "--no-zenoh",
                         "--out", str(tmp_path), says="outcome: reached")
    assert "sim_bridge" in imported
    assert imported.isdisjoint({"aiohttp", "zenoh"}), sorted(imported & {"aiohttp", "zenoh"})
