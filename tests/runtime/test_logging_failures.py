"""Logging never takes a flight down (reliability plan, R15; issue 11, finding 6).

A disk that fills up mid-flight is made real without root: the log's open file descriptor is
pointed at `/dev/full` (`os.dup2`), so every later write fails with ENOSPC exactly as on a
full disk, while the file already written stays readable.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.errors import InputError
from groundstation.link.tlog import TlogWriter
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log

DEV_FULL = Path("/dev/full")
pytestmark = pytest.mark.skipif(not DEV_FULL.exists(), reason="needs /dev/full")


def _fd_of(path: Path) -> int:
    """This process's open file descriptor on `path`."""
    target = str(path.resolve())
    for name in os.listdir("/proc/self/fd"):
        with contextlib.suppress(OSError):
            if os.readlink(f"/proc/self/fd/{name}") == target:
                return int(name)
    raise LookupError(f"{path} is not open")


@contextlib.contextmanager
def _disk_full(path: Path) -> Iterator[None]:
    """Every write to the open `path` fails with ENOSPC until the block ends."""
    fd = _fd_of(path)
    saved = os.dup(fd)
    full = os.open(DEV_FULL, os.O_WRONLY)
    try:
        os.dup2(full, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(full)


def _record(n: int) -> dict[str, object]:
    """The n-th record of a 15 Hz flight (an event: the writer does not look inside)."""
    return {"kind": "event", "t_s": n / 15}


def test_a_full_disk_mid_flight_degrades_to_memory_and_never_raises(tmp_path: Path) -> None:
    path = tmp_path / "flight.jsonl"
    writer = FlightLogWriter(path)
    writer.append({"kind": "header", "t_s": 0.0}, now_s=0.0)
    with _disk_full(path):
        for n in range(1, 31):
            writer.append(_record(n), now_s=n / 15)  # raised OSError before
        assert writer.failure is not None and "No space left on device" in writer.failure
        assert writer.new_failure() == writer.failure and writer.new_failure() is None
        writer.append({"kind": "event", "t_s": 2.0, "message": "lost"}, now_s=2.0, pin=True)
        writer.close()  # the one final attempt fails too: memory still holds the records
        kept = writer.unwritten()
    assert kept[0]["message"] == "lost" and [r["t_s"] for r in kept[1:]] == [
        n / 15 for n in range(1, 31)]
    assert [r["kind"] for r in read_flight_log(path)] == ["header"]  # what made it, whole


def test_what_memory_kept_is_written_at_the_end_when_the_disk_has_room_again(
        tmp_path: Path) -> None:
    path = tmp_path / "flight.jsonl"
    writer = FlightLogWriter(path)
    writer.append({"kind": "header", "t_s": 0.0}, now_s=0.0)
    with _disk_full(path):
        for n in range(1, 400):  # 26 s at 15 Hz: the ring keeps the last 10 s
            writer.append(_record(n), now_s=n / 15)
    writer.append({"kind": "summary", "t_s": 27.0}, now_s=27.0)
    writer.close()
    records = list(read_flight_log(path))
    assert records[0]["kind"] == "header" and records[-1]["kind"] == "summary"
    kept_ticks = [r for r in records if r["kind"] == "event"]
    assert 140 <= len(kept_ticks) <= 152 and kept_ticks[-1]["t_s"] == pytest.approx(399 / 15)
    assert writer.records_lost == 399 - len(kept_ticks) and writer.unwritten() == []


def test_a_deleted_folder_is_a_failure_and_the_kept_records_go_to_a_new_file(
        tmp_path: Path) -> None:
    path = tmp_path / "out" / "flight.jsonl"
    writer = FlightLogWriter(path)
    writer.append({"kind": "header", "t_s": 0.0}, now_s=0.0)
    writer.append(_record(1), now_s=0.2)
    shutil.rmtree(path.parent)  # writes to the open file would vanish without a word
    writer.append(_record(2), now_s=0.4)
    assert writer.failure is not None and "the file was deleted" in writer.failure
    writer.append(_record(3), now_s=0.6)
    writer.close()
    assert [r["t_s"] for r in read_flight_log(path)] == [0.0, 2 / 15, 3 / 15]
    assert writer.records_lost == 1  # record 1 went with the deleted file


def test_a_log_that_cannot_be_written_at_the_start_is_an_input_error(tmp_path: Path) -> None:
    writer = FlightLogWriter(DEV_FULL)
    with pytest.raises(InputError, match="/dev/full: cannot write the flight log: No space"):
        writer.append({"kind": "header", "t_s": 0.0}, now_s=0.0)
    writer.close()
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="cannot write the flight log"):
        FlightLogWriter(tmp_path / "file" / "flight.jsonl")


def test_the_tlog_never_raises_into_the_datagram_callback(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    tlog = TlogWriter(path, flush_period_s=0.1)
    tlog.write(b"\xfd" + bytes(20), unix_time_s=1.0)
    with _disk_full(path):
        for n in range(1000):  # raised OSError out of every flush before
            tlog.write(b"\xfd" + bytes(40), unix_time_s=1.0 + n * 0.01)
        tlog.flush(30.0)
    tlog.close()
    assert tlog.failure is not None and "No space left on device" in tlog.failure
    assert tlog.counters()["tlog_frames_lost"] > 0
    assert tlog.counters()["tlog_frames"] + tlog.counters()["tlog_frames_lost"] == 1001


def _fill_disk_in_follow(log: Path, victim: Path, until: threading.Event) -> threading.Thread:
    """A thread that, once the flight log `log` shows the `follow` phase, points the open
    `victim` at /dev/full until `until` is set (the flight is over)."""

    def watch() -> None:
        seen = b""
        while not until.is_set():
            with contextlib.suppress(OSError), log.open("rb") as file:
                file.seek(max(0, len(seen) - 64))
                seen = seen[:max(0, len(seen) - 64)] + file.read()
                if b'"phase":"follow"' in seen:
                    break
            time.sleep(0.05)
        else:
            return
        with _disk_full(victim):
            until.wait(120.0)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def _fly_with_full_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str], victim: str,
                        argv: list[str]) -> tuple[int, dict[str, object], str]:
    out = tmp_path / "out"
    done = threading.Event()
    watcher = _fill_disk_in_follow(out / "flight.jsonl", out / victim, done)
    try:
        code = main(["fly", "--no-zenoh", "--json", "--out", str(out), *argv])
    finally:
        done.set()
        watcher.join(5.0)
    printed = capsys.readouterr()
    return code, json.loads(printed.out), printed.err


@pytest.mark.realtime
def test_a_full_disk_mid_flight_lands_normally_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, summary, err = _fly_with_full_disk(tmp_path, capsys, "flight.jsonl", ["--fast"])
    assert code == 3  # was: the loop failed in `follow` and the emergency landing exit 1
    assert summary["outcome"] == "reached" and summary["collisions"] == 0
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1 and "flight log" in warning[0] and "No space left" in warning[0]
    assert "Traceback" not in err
    records = list(read_flight_log(tmp_path / "out" / "flight.jsonl"))
    assert records[0]["kind"] == "header"  # the file stays readable up to the failure


@pytest.mark.realtime
def test_the_out_folder_deleted_mid_flight_lands_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    done = threading.Event()

    def delete_in_follow() -> None:
        while not done.is_set():
            with contextlib.suppress(OSError):
                if b'"phase":"follow"' in (out / "flight.jsonl").read_bytes():
                    shutil.rmtree(out)
                    return
            time.sleep(0.05)

    deleter = threading.Thread(target=delete_in_follow, daemon=True)
    deleter.start()
    try:
        code = main(["fly", "--fast", "--no-zenoh", "--json", "--out", str(out)])
    finally:
        done.set()
        deleter.join(5.0)
    printed = capsys.readouterr()
    assert code == 3 and "the file was deleted" in printed.err
    assert json.loads(printed.out)["outcome"] == "reached"
    records = list(read_flight_log(out / "flight.jsonl"))  # made anew at the end
    kinds = [r["kind"] for r in records]
    assert kinds[0] == "header" and "end" in kinds and kinds[-1] == "summary"


@pytest.mark.realtime
def test_a_full_disk_under_the_tlog_never_stops_the_flight(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, summary, err = _fly_with_full_disk(tmp_path, capsys, "flight.tlog", [])
    assert code == 3
    assert summary["outcome"] == "reached" and summary["collisions"] == 0
    assert ".tlog:" in err and "frames lost" in err and "Traceback" not in err
    end = next(r for r in read_flight_log(tmp_path / "out" / "flight.jsonl")
               if r["kind"] == "end")
    assert end["landed_t_s"] is not None and end["link_counters"]["tlog_frames_lost"] > 0


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], message: str) -> None:
    assert main(["fly", "--fast", "--no-zenoh", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_an_out_that_cannot_be_made_is_an_error_before_connecting(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    existing = tmp_path / "a-file"
    existing.write_text("")
    _one_line_error(capsys, ["--out", str(existing)], "exists and is not a folder")
    _one_line_error(capsys, ["--out", "/proc/groundstation-flight"],
                    "--out /proc/groundstation-flight: cannot make the folder")


@pytest.mark.realtime  # connects to the in-process emulator first (about 5 s)
def test_a_log_on_dev_full_is_an_error_before_take_off(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "dev-full"
    out.mkdir()
    (out / "flight.jsonl").symlink_to(DEV_FULL)
    _one_line_error(capsys, ["--out", str(out)],
                    "cannot write the flight log: No space left on device")


@pytest.fixture
def small_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 200 kB tmpfs (the issue's full disk), or a skip where `mount` is not allowed."""
    where = tmp_path / "tmpfs"
    where.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(where)],
                             capture_output=True, check=False)
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)


@pytest.mark.realtime
def test_a_flight_onto_a_200_kb_tmpfs_lands_and_exits_3(
        small_tmpfs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = small_tmpfs / "flight"
    code = main(["fly", "--fast", "--no-zenoh", "--json", "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 3  # was: exit 1, the loop failed in `follow`, the landing not confirmed
    summary = json.loads(printed.out)
    assert summary["outcome"] == "reached" and summary["collisions"] == 0
    assert "Traceback" not in printed.err and "No space left on device" in printed.err
    assert not (out / "flight.png").exists()  # no empty plot left behind
    # On the full disk, `patterns` is one line and exit 2.
    assert main(["patterns", "--out", str(small_tmpfs / "tiles.pdf")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "No space left on device" in err
