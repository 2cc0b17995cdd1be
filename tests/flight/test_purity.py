"""The flight core is pure: importing it loads no event loop, no I/O library, no analysis.

A fresh interpreter imports `groundstation.flight` and every module in it, then reports
what `sys.modules` holds. `import asyncio` loads the whole event-loop machinery
(`asyncio.base_events`, `asyncio.unix_events`, ...), so those names stand for "asyncio".
`selectors` is not asserted on: numpy/scipy's own start-up imports `subprocess`, which
loads it, without any event loop.
"""

from __future__ import annotations

import json
import subprocess
import sys

FORBIDDEN_PACKAGES = ("zenoh", "cv2", "av", "matplotlib", "pymavlink", "control")
FORBIDDEN_MODULES = ("asyncio", "asyncio.events", "asyncio.base_events", "asyncio.unix_events",
                     "asyncio.selector_events", "scipy.signal")

PROBE = """
import importlib, json, pkgutil, sys
import groundstation.flight as flight
names = [m.name for m in pkgutil.iter_modules(flight.__path__)]
for name in names:
    importlib.import_module(f"groundstation.flight.{name}")
print(json.dumps({"flight": names, "modules": sorted(sys.modules)}))
"""


def test_importing_the_flight_core_loads_no_loop_io_or_analysis_library() -> None:
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          check=True, timeout=60)
    report = json.loads(done.stdout)
    assert {"core", "navigator", "estimator", "safety", "tick_io"} <= set(report["flight"])
    loaded = set(report["modules"])
    assert "groundstation.flight.core" in loaded
    packages = {name.split(".")[0] for name in loaded}
    assert sorted(packages & set(FORBIDDEN_PACKAGES)) == []
    assert sorted(loaded & set(FORBIDDEN_MODULES)) == []
    assert sorted(m for m in loaded if m.startswith("scipy.signal.")) == []
