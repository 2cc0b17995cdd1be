"""A fleet on one machine: N vehicles flying at once in real time, each a ground station with
its own emulated vehicle on its own ports.

    python bench/bench_fleet.py [--sizes 1 2 5 10] [--scenario configs/fig14_room.toml] \
        [--one-emulator]

Per vehicle: `python -m sim_bridge` (MAVLink over UDP, MJPEG camera over HTTP, free 127.0.0.1
ports) and `groundstation fly --link mavlink+udp://...` in its own process, zenoh off on both
(a bus per vehicle is the user's choice, not the loop's cost). The N emulators are started and
serving before the N ground stations start, all at once. `--one-emulator`: one emulator process
hosts all N vehicles instead (the scenario plus N ghost `[[vehicles]]` on its mission, so they
fly through one another as N separate rooms would let them), each still on its own ports; its
CPU is shared out over the N.

Printed per N: vehicles that reached the goal (the emulator's truth), collisions, overruns per
1,000 ticks, latency p99 (frame capture to command sent) and tick compute p99 over every tick of
every vehicle, and the CPU per vehicle (share of one core) of the ground station and of the
emulator. CPU is sampled from /proc every 0.25 s and counted over each flight's own window
(first tick to the end record), so start-up imports are not in it. The first row, N = 1, is the
baseline the other rows are read against (`x N=1` columns).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import percentiles
from groundstation.scenario import load_scenario
from tests.runtime.processes import Process, end_all, final_score, start_emulator, start_fly

REPO = Path(__file__).resolve().parent.parent
TICKS_PER_S = os.sysconf("SC_CLK_TCK")
SAMPLE_PERIOD_S = 0.25


class CpuSampler:
    """Each process's CPU seconds (user + system, from /proc/PID/stat), sampled on the wall
    clock until `stop()`."""

    def __init__(self) -> None:
        self.samples: dict[int, list[tuple[float, float]]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def watch(self, pid: int) -> None:
        self.samples.setdefault(pid, [])

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def share(self, pid: int, start_unix_s: float, end_unix_s: float) -> float:
        """CPU seconds per wall second of `pid` between the two times (share of one core)."""
        inside = [s for s in self.samples[pid] if start_unix_s <= s[0] <= end_unix_s]
        if len(inside) < 2:
            return float("nan")
        (t0, c0), (t1, c1) = inside[0], inside[-1]
        return (c1 - c0) / (t1 - t0)

    def _run(self) -> None:
        while not self._stop.wait(SAMPLE_PERIOD_S):
            now = time.time()
            for pid, samples in list(self.samples.items()):
                try:
                    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
                except (FileNotFoundError, ProcessLookupError):
                    continue  # exited: its last sample stays the end of its window
                samples.append((now, (int(fields[11]) + int(fields[12])) / TICKS_PER_S))


@dataclass(frozen=True)
class Row:
    vehicles: int
    reached: int
    collisions: int
    overruns_per_1000: float
    latency_p99_ms: float
    compute_p99_ms: float
    gs_cpu_share: float  # per vehicle, of one core
    sim_cpu_share: float


def flight_window(records: list[dict[str, Any]]) -> tuple[float, float]:
    """Unix times of the first tick and of the end record."""
    start = records[0]["unix_time_s"]
    ticks = [r for r in records if r["kind"] == "tick"]
    end = next(r for r in records if r["kind"] == "end")
    return start + ticks[0]["t_s"], start + end["t_s"]


def read_log(folder: Path) -> list[dict[str, Any]]:
    with (folder / "flight.jsonl").open() as lines:
        return [json.loads(line) for line in lines if line.strip()]


def free_udp_run(n: int) -> int:
    """A port p with p .. p + n - 1 all free on 127.0.0.1 (the ground stations of one
    emulator's N vehicles: its `--mavlink-gcs` port plus k)."""
    for _ in range(200):
        base = random.randint(20000, 60000 - n)
        sockets = []
        try:
            for port in range(base, base + n):
                taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sockets.append(taken)
                taken.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for taken in sockets:
                taken.close()
    raise RuntimeError(f"no {n} free consecutive UDP ports")


def start_shared_emulator(n: int, scenario: Path, folder: Path) -> tuple[Process, list[int]]:
    """One `python -m sim_bridge` hosting N ghost vehicles on the scenario's mission; and the
    UDP port of each one's ground station."""
    ghosts = "".join(
        f'\n[[vehicles]]\nname = "v{k}"\nstart = [{{start}}]\ngoal = [{{goal}}]\nsolid = false\n'
        for k in range(n))
    mission = load_scenario(scenario).mission
    shared = folder / "shared.toml"
    shared.write_text(scenario.read_text() + ghosts.format(
        start=", ".join(map(str, mission.start)), goal=", ".join(map(str, mission.goal))))
    gcs = free_udp_run(n)
    sim = Process([sys.executable, "-m", "sim_bridge", "--scenario", str(shared), "--seed", "1",
                   "--mavlink-port", "0", "--camera-port", "0", "--mavlink-gcs",
                   f"127.0.0.1:{gcs}"], REPO)
    sim.wait_for_line("sim_bridge: clock: real time", 30.0)
    return sim, [gcs + k for k in range(n)]


def fly_fleet(n: int, scenario: Path, folder: Path, *, one_emulator: bool = False) -> Row:
    """N emulators (or one hosting all N) serving, then N ground stations started at once;
    every flight to its end."""
    sampler = CpuSampler()
    sims: list[Process] = []
    flights: list[Process] = []
    try:
        ports: list[int] = []
        if one_emulator:
            shared, ports = start_shared_emulator(n, scenario, folder)
            sims.append(shared)
            sampler.watch(shared.proc.pid)
        for k in range(0 if one_emulator else n):
            sim, gcs = start_emulator(scenario, seed=k + 1)
            sims.append(sim)
            ports.append(gcs)
            sampler.watch(sim.proc.pid)
        sampler.start()
        flights = [start_fly(port, scenario, folder / f"v{k}") for k, port in enumerate(ports)]
        for flight in flights:
            sampler.watch(flight.proc.pid)
        for flight in flights:
            flight.finish(300.0)
        for sim in sims:
            sim.proc.terminate()
            sim.finish(30.0)
    finally:
        sampler.stop()
        end_all(*flights, *sims)
    logs = [read_log(folder / f"v{k}") for k in range(n)]
    scores = final_score(sims[0])["vehicles"] if one_emulator else [final_score(s) for s in sims]
    ticks = [t for records in logs for t in records if t["kind"] == "tick"]
    windows = [flight_window(records) for records in logs]
    latency = [t["timing"]["latency_ms"] for t in ticks if t["timing"]["latency_ms"] is not None]
    if one_emulator:  # the one process over the whole fleet's window, shared out
        whole = (min(w[0] for w in windows), max(w[1] for w in windows))
        sim_cpu_share = sampler.share(sims[0].proc.pid, *whole) / n
    else:
        sim_cpu_share = sum(sampler.share(s.proc.pid, *w)
                            for s, w in zip(sims, windows, strict=True)) / n
    return Row(
        vehicles=n,
        reached=sum(bool(s["reached_goal"]) for s in scores),
        collisions=sum(int(s["collisions"]) for s in scores),
        overruns_per_1000=1000.0 * sum(bool(t["timing"]["overrun"]) for t in ticks)
        / max(1, len(ticks)),
        latency_p99_ms=percentiles(latency, (99,))[0],
        compute_p99_ms=percentiles([t["timing"]["compute_ms"] for t in ticks], (99,))[0],
        gs_cpu_share=sum(sampler.share(f.proc.pid, *w) for f, w in zip(flights, windows,
                                                                        strict=True)) / n,
        sim_cpu_share=sim_cpu_share,
    )


def report(rows: list[Row]) -> None:
    base = rows[0]
    print(f"{'N':>3} {'reached':>8} {'collisions':>10} {'overruns/1k':>11} {'latency p99':>12} "
          f"{'x N=1':>6} {'compute p99':>12} {'x N=1':>6} {'GS CPU/veh':>10} {'x N=1':>6} "
          f"{'sim CPU/veh':>11}")
    for r in rows:
        print(f"{r.vehicles:>3} {r.reached:>5}/{r.vehicles:<2} {r.collisions:>10} "
              f"{r.overruns_per_1000:>11.2f} {r.latency_p99_ms:>10.1f}ms "
              f"{r.latency_p99_ms / base.latency_p99_ms:>6.2f} {r.compute_p99_ms:>10.2f}ms "
              f"{r.compute_p99_ms / base.compute_p99_ms:>6.2f} {r.gs_cpu_share:>10.3f} "
              f"{r.gs_cpu_share / base.gs_cpu_share:>6.2f} {r.sim_cpu_share:>11.3f}")
    print("(goal: N = 10 on this machine, every vehicle reached, < 1 overrun per 1,000 ticks, "
          "latency p99 <= 20 ms)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 5, 10])
    parser.add_argument("--scenario", type=Path, default=REPO / "configs" / "fig14_room.toml")
    parser.add_argument("--one-emulator", action="store_true",
                        help="one emulator process hosts all N vehicles")
    args = parser.parse_args()
    emulators = "one emulator for all" if args.one_emulator else "one emulator per vehicle"
    print(f"{os.cpu_count()} cores; scenario {args.scenario.name}; {emulators}")
    rows = []
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as temp:
            rows.append(fly_fleet(n, args.scenario.resolve(), Path(temp),
                                  one_emulator=args.one_emulator))
        print(f"  N = {n} flown", flush=True)
    report(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
