"""The live map's cost: a real-time flight watched by a headless Chromium, beside the same
flight unwatched, in the same run.

    python bench/bench_view.py [--pairs 1] [--scenario configs/fig14_room.toml]

Each pair flies `groundstation fly` of the scenario twice in real time (the in-process
emulator over real UDP, the bus on a loopback port in both): once with `--view` and a
headless Chromium (Debian's `chromium` and `chromium-driver`, driven by Selenium) on the
page, once without either. Printed per flight: the page's update rate (DOM updates of the
drone marker a second, counted in the page by a MutationObserver on the marker's
`transform`, from its first update to its last), the longest gap between two updates, and the
ground station's CPU (share of one core, from /proc of the `fly` process over the flight's
own window, first tick to the end record, as bench_fleet.py counts it); then the CPU with the
viewer over the CPU without it, as a ratio. Chromium's own CPU is not in the figures: it is
the operator's browser, not the ground station.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.bench_fleet import CpuSampler, flight_window, read_log
from tests.support.ports import free_tcp_port

REPO = Path(__file__).resolve().parent.parent
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
FLIGHT_TIMEOUT_S = 240.0
# Installed once the page has loaded: every new `transform` of a drone marker is one update.
COUNT_UPDATES = """
window.markerUpdates = [];
new MutationObserver((changes) => {
  for (const c of changes) {
    if (c.attributeName === "transform" && c.target.classList.contains("drone")) {
      window.markerUpdates.push(performance.now());
    }
  }
}).observe(document.getElementById("map"), {attributes: true, subtree: true,
                                           attributeFilter: ["transform"]});
"""
READ_UPDATES = "return window.markerUpdates;"


@dataclass(frozen=True)
class Flight:
    viewed: bool
    outcome: str
    cpu_share: float  # of one core, over the flight's window
    updates: int = 0  # drone-marker updates the page made
    update_hz: float = float("nan")
    longest_gap_ms: float = float("nan")


def start_fly(scenario: Path, out: Path, stderr: Path, *, view: bool) -> subprocess.Popen[bytes]:
    view_args = ["--view", "--view-port", "0"] if view else []
    with stderr.open("wb") as err:
        return subprocess.Popen(
            [sys.executable, "-m", "groundstation", "fly", "--scenario", str(scenario),
             *view_args, "--zenoh-listen", f"tcp/127.0.0.1:{free_tcp_port()}",
             "--out", str(out), "--json"],
            cwd=REPO, stdout=subprocess.PIPE, stderr=err,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def page_address(proc: subprocess.Popen[bytes], stderr: Path) -> str:
    deadline = time.monotonic() + 60.0
    while not (found := re.search(r"view: (http://\S+)", stderr.read_text())):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"fly --view printed no address: {stderr.read_text()}")
        time.sleep(0.05)
    return found.group(1)


def chromium(profile: Path) -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--no-first-run", f"--user-data-dir={profile}", "--window-size=1280,860"):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))


def fly(scenario: Path, folder: Path, *, view: bool) -> Flight:
    out, stderr = folder / "flight", folder / "fly.stderr"
    sampler = CpuSampler()
    proc = start_fly(scenario, out, stderr, view=view)
    sampler.watch(proc.pid)
    sampler.start()
    browser = None
    try:
        stamps: list[float] = []
        if view:
            browser = chromium(folder / "chromium")
            browser.get(page_address(proc, stderr))
            browser.execute_script(COUNT_UPDATES)
        summary = json.loads(proc.communicate(timeout=FLIGHT_TIMEOUT_S)[0].splitlines()[-1])
        if browser is not None:  # the page keeps what it counted after the flight
            stamps = browser.execute_script(READ_UPDATES)
    finally:
        if browser is not None:
            browser.quit()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        sampler.stop()
    share = sampler.share(proc.pid, *flight_window(read_log(out)))
    if len(stamps) < 2:
        return Flight(view, summary["outcome"], share, len(stamps))
    gaps_ms = [b - a for a, b in itertools.pairwise(stamps)]
    return Flight(view, summary["outcome"], share, len(stamps),
                  (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000.0), max(gaps_ms))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=1,
                        help="flights with and without the viewer (alternating)")
    parser.add_argument("--scenario", type=Path, default=REPO / "configs" / "fig14_room.toml")
    args = parser.parse_args()
    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        raise SystemExit("needs Debian's chromium and chromium-driver")
    flights: list[Flight] = []
    with tempfile.TemporaryDirectory(prefix="bench_view_") as tmp:
        for n in range(args.pairs):
            for view in (True, False):
                folder = Path(tmp) / f"{n}-{'view' if view else 'plain'}"
                folder.mkdir()
                flights.append(flight := fly(args.scenario, folder, view=view))
                print(f"{'with viewer' if view else 'no viewer  '}: {flight.outcome:8} "
                      f"gs CPU {flight.cpu_share:6.1%} of a core"
                      + (f", page {flight.update_hz:5.1f} marker updates/s "
                         f"({flight.updates} in all, longest gap {flight.longest_gap_ms:.0f} "
                         "ms)" if view else ""), flush=True)
    viewed = [f.cpu_share for f in flights if f.viewed]
    plain = [f.cpu_share for f in flights if not f.viewed]
    print(f"gs CPU with the viewer / without: {sum(viewed) / sum(plain):.2f}x "
          f"({sum(viewed) / len(viewed):.1%} vs {sum(plain) / len(plain):.1%} of a core, "
          f"{args.pairs} pair(s))")


if __name__ == "__main__":
    main()
