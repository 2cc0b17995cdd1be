"""Child processes for the multi-process tests: their output lines, collected by threads."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any

from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port, free_udp_port


class Process:
    """A child process whose stdout and stderr lines are collected by threads."""

    def __init__(self, argv: list[str], cwd: Path) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._readers = [threading.Thread(target=self._read, args=(stream, sink), daemon=True)
                         for stream, sink in ((self.proc.stdout, self.stdout),
                                              (self.proc.stderr, self.stderr))]
        for reader in self._readers:
            reader.start()

    def _read(self, stream: IO[str] | None, sink: list[str]) -> None:
        assert stream is not None
        for line in stream:
            sink.append(line)
            self.lines.put(line)

    def wait_for_line(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if text in self.lines.get(timeout=0.2):
                    return
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
        raise AssertionError(f"no {text!r} within {timeout_s} s: {''.join(self.stderr)[-2000:]}")

    def finish(self, timeout_s: float) -> int:
        """Wait for the exit (killing it after `timeout_s`), read it out, close the pipes."""
        try:
            return self.proc.wait(timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(5)
            for reader in self._readers:
                reader.join(5)
            for stream in (self.proc.stdout, self.proc.stderr):
                if stream is not None:
                    stream.close()


def start_emulator(scenario: Path, seed: int) -> tuple[Process, int]:
    """`python -m sim_bridge` on free ports, running in real time; and the UDP port of the
    ground station it sends to (`start_fly` listens there)."""
    vehicle, gcs, camera = free_udp_port(), free_udp_port(), free_tcp_port()
    sim = Process([sys.executable, "-m", "sim_bridge", "--scenario", str(scenario), "--seed",
                   str(seed), "--mavlink-port", str(vehicle), "--camera-port", str(camera),
                   "--mavlink-gcs", f"127.0.0.1:{gcs}"], REPO_ROOT)
    sim.wait_for_line("sim_bridge: clock: real time", 20.0)
    return sim, gcs


def start_fly(gcs_port: int, scenario: Path, out: Path, *options: str,
              zenoh_listen: str | None = None) -> Process:
    """`groundstation fly` over MAVLink to the emulator of `start_emulator`, with more
    `options`; its zenoh bus only when given an endpoint (two ground stations in a row, or
    beside other tests, need no free 7447)."""
    bus = ["--no-zenoh"] if zenoh_listen is None else ["--zenoh-listen", zenoh_listen]
    return Process([sys.executable, "-m", "groundstation.cli", "fly", "--link",
                    f"mavlink+udp://127.0.0.1:{gcs_port}", "--scenario", str(scenario),
                    "--out", str(out), *bus, *options], REPO_ROOT)


def end_all(*processes: Process | None) -> None:
    """Kill whatever still runs (a failed test) and read every process out."""
    for process in processes:
        if process is not None:
            if process.proc.poll() is None:
                process.proc.kill()
            process.finish(5.0)


def final_score(sim: Process) -> dict[str, Any]:
    """The emulator's score, the JSON object it prints last."""
    return dict(json.loads(sim.stdout[-1]))
