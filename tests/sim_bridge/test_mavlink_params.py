"""The emulated autopilots' parameters: the table's rules and persistence, and the PARAM_*
protocol answered in real pymavlink frames (both value encodings, paced lists, FTP NAK)."""

from __future__ import annotations

import itertools
import json
import math
import struct
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.mavlink.param_protocol import (
    ENCODING,
    FTP_ERR_UNKNOWN_COMMAND,
    FTP_OP_NAK,
    PARAM_PACE_S,
    ParameterServer,
    param_id,
)
from sim_bridge.mavlink.parameters import (
    INT_LIMITS,
    PERSONALITIES,
    REAL32,
    ParameterError,
    ParameterTable,
)

GCS = (255, 190)


def test_every_personality_has_real_names_types_and_defaults_in_range() -> None:
    for name, specs in PERSONALITIES.items():
        table = ParameterTable.for_autopilot(name)
        assert len(table) == len(specs) == len({s.name for s in specs}), name
        for (spec, value), i in zip(table, range(len(table)), strict=True):
            assert table.index(spec.name) == i and value == spec.default
            assert spec.param_type == REAL32 or spec.param_type in INT_LIMITS
            assert spec.meaning
    ardupilot = ParameterTable.for_autopilot("ardupilot")
    assert ardupilot.get("FS_GCS_TIMEOUT") == 5.0 and ardupilot.get("GUID_TIMEOUT") == 3.0
    assert ardupilot.get("SYSID_MYGCS") == 255.0
    px4 = ParameterTable.for_autopilot("px4")
    assert px4.get("COM_OF_LOSS_T") == 1.0 and px4.get("COM_DL_LOSS_T") == 10.0
    with pytest.raises(KeyError):
        ParameterTable.for_autopilot("betaflight")


def test_set_converts_like_the_firmware_and_tells_subscribers() -> None:
    table = ParameterTable.for_autopilot("ardupilot")
    seen: list[tuple[str, float]] = []
    table.subscribe(lambda name, value: seen.append((name, value)))
    assert table.set("FS_GCS_ENABLE", 4.999) == 5.0  # nudged, then truncated (AP_Param)
    assert table.set("FS_GCS_ENABLE", 1000) == 127.0  # clamped to INT8
    assert table.set("FS_GCS_TIMEOUT", 0.1) == struct.unpack("<f", struct.pack("<f", 0.1))[0]
    assert table.set("FS_GCS_TIMEOUT", 0.1) == table.get("FS_GCS_TIMEOUT")  # no change: no call
    assert table.set("FS_GCS_TIMEOUT", 500.0) == 500.0  # the documented range is not enforced
    assert [n for n, _ in seen] == ["FS_GCS_ENABLE", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT",
                                    "FS_GCS_TIMEOUT"]
    for bad in (math.nan, math.inf):
        with pytest.raises(ParameterError):
            table.set("FS_GCS_TIMEOUT", bad)
    with pytest.raises(ParameterError):
        table.set("NO_SUCH_PARAM", 1.0)


def test_changed_values_persist_in_the_store_and_come_back(tmp_path: Path) -> None:
    store = tmp_path / "params.json"
    table = ParameterTable.for_autopilot("px4", store)
    assert not store.exists()  # nothing changed yet
    table.set("COM_OF_LOSS_T", 2.5)
    table.set("NAV_DLL_ACT", 3)
    assert json.loads(store.read_text())["values"] == {"COM_OF_LOSS_T": 2.5, "NAV_DLL_ACT": 3.0}
    again = ParameterTable.for_autopilot("px4", store)
    assert again.get("COM_OF_LOSS_T") == 2.5 and again.get("NAV_DLL_ACT") == 3.0
    again.set("COM_OF_LOSS_T", 1.0)  # back to the default: no longer stored
    assert json.loads(store.read_text())["values"] == {"NAV_DLL_ACT": 3.0}


class Wire:
    """A ParameterServer behind real frames: requests packed by a GCS, answers parsed back."""

    def __init__(self, autopilot: str) -> None:
        self.table = ParameterTable.for_autopilot(autopilot)
        self.vehicle_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.gcs = mavlink.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
        self.parser = mavlink.MAVLink(None)
        self.out: list[tuple[float, Any]] = []
        self.said: list[str] = []
        self.t_s = 0.0
        self.server = ParameterServer(
            self.table, self.vehicle_mav, self._emit, encoding=ENCODING[autopilot],
            say=lambda severity, text: self.said.append(text))

    def _emit(self, message: Any) -> None:
        parsed = self.parser.parse_char(bytes(message.pack(self.vehicle_mav)))
        assert parsed is not None and parsed.get_type() != "BAD_DATA"
        self.out.append((self.t_s, parsed))

    def send(self, message: Any) -> None:
        parsed = self.parser.parse_char(bytes(message.pack(self.gcs)))
        self.server.handle(parsed, self.t_s)

    def run_until(self, t_end_s: float) -> None:
        while (due := self.server.next_due_s()) <= t_end_s:
            self.t_s = due
            self.server.pump(due)
        self.t_s = t_end_s

    def values(self) -> list[Any]:
        return [m for _, m in self.out if m.get_type() == "PARAM_VALUE"]


def test_request_list_sends_every_value_with_index_and_count_paced() -> None:
    wire = Wire("ardupilot")
    wire.send(wire.gcs.param_request_list_encode(1, 1))
    assert len(wire.values()) == 1  # the first at once
    wire.run_until(1.0)
    values = wire.values()
    assert [v.param_index for v in values] == list(range(len(wire.table)))
    assert {v.param_count for v in values} == {len(wire.table)}
    assert [param_id(v) for v in values] == [s.name for s in wire.table.specs]
    times = [t for t, m in wire.out]
    assert min(b - a for a, b in itertools.pairwise(times)) >= PARAM_PACE_S - 1e-9
    sysid = next(v for v in values if param_id(v) == "SYSID_MYGCS")
    assert sysid.param_type == mavlink.MAV_PARAM_TYPE_INT16 and sysid.param_value == 255.0


def test_a_new_list_request_restarts_the_list() -> None:
    wire = Wire("px4")
    wire.send(wire.gcs.param_request_list_encode(1, 1))
    wire.run_until(3 * PARAM_PACE_S)
    wire.send(wire.gcs.param_request_list_encode(1, 1))
    wire.run_until(1.0)
    indices = [v.param_index for v in wire.values()]
    assert indices[:4] == [0, 1, 2, 3] and indices[4:] == list(range(len(wire.table)))


def test_read_by_name_and_by_index_and_unknown_gets_nothing() -> None:
    wire = Wire("ardupilot")
    wire.send(wire.gcs.param_request_read_encode(1, 1, b"GUID_TIMEOUT", -1))
    wire.send(wire.gcs.param_request_read_encode(1, 1, b"", 2))
    wire.send(wire.gcs.param_request_read_encode(1, 1, b"NOT_A_PARAM", -1))
    wire.send(wire.gcs.param_request_read_encode(1, 1, b"", 999))
    got = [(param_id(v), v.param_index) for v in wire.values()]
    assert got == [("GUID_TIMEOUT", wire.table.index("GUID_TIMEOUT")),
                   (wire.table.specs[2].name, 2)]


def test_ardupilot_set_casts_whatever_type_and_answers_the_stored_value() -> None:
    wire = Wire("ardupilot")
    wire.send(wire.gcs.param_set_encode(1, 1, b"FS_GCS_TIMEOUT", 8.5,
                                        mavlink.MAV_PARAM_TYPE_REAL32))
    wire.send(wire.gcs.param_set_encode(1, 1, b"FS_GCS_ENABLE", 5.0,
                                        mavlink.MAV_PARAM_TYPE_REAL32))  # type not looked at
    wire.send(wire.gcs.param_set_encode(1, 1, b"FS_GCS_TIMEOUT", math.nan,
                                        mavlink.MAV_PARAM_TYPE_REAL32))  # ignored
    wire.send(wire.gcs.param_set_encode(1, 1, b"NOPE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
    got = [(param_id(v), v.param_value, v.param_type) for v in wire.values()]
    assert got == [("FS_GCS_TIMEOUT", 8.5, mavlink.MAV_PARAM_TYPE_REAL32),
                   ("FS_GCS_ENABLE", 5.0, mavlink.MAV_PARAM_TYPE_INT8)]
    assert wire.table.get("FS_GCS_TIMEOUT") == 8.5 and wire.said == []


def _bits(value: int) -> float:
    return float(struct.unpack("<f", struct.pack("<i", value))[0])


def test_px4_sends_integers_bytewise_and_refuses_a_type_mismatch() -> None:
    wire = Wire("px4")
    wire.send(wire.gcs.param_request_read_encode(1, 1, b"COM_DL_LOSS_T", -1))
    (dl,) = wire.values()
    assert dl.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", dl.param_value))[0] == 10
    wire.send(wire.gcs.param_set_encode(1, 1, b"COM_DL_LOSS_T", 20.0,
                                        mavlink.MAV_PARAM_TYPE_REAL32))
    assert wire.said == ["[pm] param types mismatch param: COM_DL_LOSS_T"]
    assert len(wire.values()) == 1 and wire.table.get("COM_DL_LOSS_T") == 10.0
    wire.send(wire.gcs.param_set_encode(1, 1, b"COM_DL_LOSS_T", _bits(20),
                                        mavlink.MAV_PARAM_TYPE_INT32))
    wire.send(wire.gcs.param_set_encode(1, 1, b"COM_OF_LOSS_T", 2.0,
                                        mavlink.MAV_PARAM_TYPE_REAL32))
    wire.send(wire.gcs.param_set_encode(1, 1, b"NOPE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert wire.table.get("COM_DL_LOSS_T") == 20.0 and wire.table.get("COM_OF_LOSS_T") == 2.0
    assert [v.param_value for v in wire.values()[1:]] == [_bits(20), 2.0]
    assert wire.said[-1] == "[pm] unknown param: NOPE"


def test_any_ftp_request_is_answered_with_a_nak_to_its_sender() -> None:
    wire = Wire("ardupilot")
    name = b"@PARAM/param.pck"
    request = struct.pack("<HBBBBBBI", 7, 3, 4, len(name), 0, 0, 0, 0) + name  # OpenFileRO
    wire.send(wire.gcs.file_transfer_protocol_encode(0, 1, 1, list(request.ljust(251, b"\0"))))
    (reply,) = [m for _, m in wire.out]
    assert reply.get_type() == "FILE_TRANSFER_PROTOCOL"
    assert (reply.target_system, reply.target_component) == GCS
    seq, session, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(reply.payload))
    assert (seq, session, opcode, size, req_opcode) == (8, 3, FTP_OP_NAK, 1, 4)
    assert reply.payload[12] == FTP_ERR_UNKNOWN_COMMAND
