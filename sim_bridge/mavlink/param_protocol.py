"""The MAVLink parameter protocol over a `ParameterTable`, as ArduPilot and PX4 serve it.

- PARAM_REQUEST_LIST: every PARAM_VALUE (with its index and the count), paced one per
  `pace_s` so that a burst does not overrun a UDP receive buffer; a new request restarts it.
- PARAM_REQUEST_READ: by name (param_index -1) or by index; an unknown one gets no answer.
- PARAM_SET: stored as the firmware stores it, answered with the stored value's PARAM_VALUE.
- FILE_TRANSFER_PROTOCOL: this vehicle serves no MAVFTP files; every request is answered with a
  NAK (ERR_UnknownCommand), so a client that tries MAVFTP first (MAVProxy fetches parameters
  as @PARAM/param.pck) falls back to PARAM_REQUEST_LIST at once instead of timing out.

The two encodings of a value in PARAM_VALUE.param_value / PARAM_SET.param_value:
- "cast" (ArduPilot, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST): the number as a float;
  the SET's param_type is not looked at, the parameter's own type decides.
- "bytewise" (PX4, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE): an INT32's four bytes carried
  in the float field. A SET whose type is not the parameter's is refused (a STATUSTEXT
  "[pm] param types mismatch param: NAME", no PARAM_VALUE), as PX4's mavlink_parameters.cpp does.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.mavlink.parameters import (
    INT32,
    PARAM_ID_LEN,
    REAL32,
    ParameterError,
    ParameterTable,
    ParamSpec,
)

Encoding = Literal["cast", "bytewise"]
ENCODING: dict[str, Encoding] = {"ardupilot": "cast", "px4": "bytewise", "generic": "cast"}
HANDLED = frozenset(
    {"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "FILE_TRANSFER_PROTOCOL"})
"""The messages `ParameterServer.handle` reads."""
PARAM_PACE_S = 0.005  # 200 PARAM_VALUE/s: a 30-parameter list in 0.15 s, no burst
FTP_OP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_PAYLOAD_LEN = 251
Say = Callable[[int, str], None]  # STATUSTEXT (MAV_SEVERITY_*, text)


def _int_bits_as_float(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def _float_bits_as_int(value: float) -> int:
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


def param_id(message: Any) -> str:
    """The NUL-padded 16-character name of a PARAM_* message as text."""
    raw = message.param_id
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\0", 1)[0][:PARAM_ID_LEN]


class ParameterServer:
    """Answers the parameter messages for one vehicle; PARAM_VALUE goes out through `emit`."""

    def __init__(
        self,
        table: ParameterTable,
        mav: mavlink.MAVLink,
        emit: Callable[[mavlink.MAVLink_message], None],
        *,
        encoding: Encoding,
        say: Say,
        pace_s: float = PARAM_PACE_S,
    ) -> None:
        self.table = table
        self._mav = mav
        self._emit = emit
        self._encoding = encoding
        self._say = say
        self._pace_s = pace_s
        self._next_index: int | None = None  # the list being sent: next index, None = idle
        self._next_due_s = math.inf

    # ----- scheduled output: the paced list ---------------------------------------------------

    def next_due_s(self) -> float:
        return self._next_due_s

    def pump(self, t_s: float) -> None:
        """Send the list's next PARAM_VALUE if it is due."""
        if self._next_index is None or t_s < self._next_due_s:
            return
        self._send(self._next_index)
        self._next_index += 1
        if self._next_index >= len(self.table):
            self._next_index, self._next_due_s = None, math.inf
        else:
            self._next_due_s = t_s + self._pace_s

    # ----- input ------------------------------------------------------------------------------

    def handle(self, message: Any, t_s: float) -> None:
        """One message of `HANDLED`, already checked to be addressed to this vehicle."""
        kind = message.get_type()
        if kind == "PARAM_REQUEST_LIST":
            self._next_index, self._next_due_s = 0, t_s
            self.pump(t_s)  # the first one at once, the rest paced
        elif kind == "PARAM_REQUEST_READ":
            self._read(message)
        elif kind == "PARAM_SET":
            self._set(message)
        else:
            self._ftp_nak(message)

    def _read(self, m: Any) -> None:
        if m.param_index >= 0:
            if m.param_index < len(self.table):
                self._send(int(m.param_index))
            return
        name = param_id(m)
        if name in self.table:
            self._send(self.table.index(name))

    def _set(self, m: Any) -> None:
        name = param_id(m)
        if name not in self.table:
            if self._encoding == "bytewise":
                self._say(mavlink.MAV_SEVERITY_INFO, f"[pm] unknown param: {name}")
            return
        spec = self.table.spec(name)
        value = self._decoded(spec, m)
        if value is None:
            self._say(mavlink.MAV_SEVERITY_INFO, f"[pm] param types mismatch param: {name}")
            return
        try:
            self.table.set(name, value)
        except ParameterError:
            return  # NaN or infinity: ignored without an answer, as both firmwares do
        self._send(self.table.index(name))

    def _decoded(self, spec: ParamSpec, m: Any) -> float | None:
        """The SET's value in the parameter's own type; None if its type is refused."""
        if self._encoding == "cast":
            return float(m.param_value)
        if spec.param_type == REAL32 and m.param_type == mavlink.MAV_PARAM_TYPE_REAL32:
            return float(m.param_value)
        if spec.param_type == INT32 and m.param_type == mavlink.MAV_PARAM_TYPE_INT32:
            return float(_float_bits_as_int(m.param_value))
        return None

    # ----- output -----------------------------------------------------------------------------

    def _send(self, index: int) -> None:
        spec = self.table.specs[index]
        value = self.table.get(spec.name)
        wire = value
        if self._encoding == "bytewise" and spec.param_type != REAL32:
            wire = _int_bits_as_float(value)
        self._emit(self._mav.param_value_encode(
            spec.name.encode("ascii"), wire, spec.param_type, len(self.table), index))

    def _ftp_nak(self, m: Any) -> None:
        request = bytes(m.payload)
        seq, session, opcode = struct.unpack_from("<HBB", request)
        # Header: seq, session, opcode, size, req_opcode, burst_complete, padding, offset.
        reply = struct.pack("<HBBBBBBIB", (seq + 1) % 65536, session, FTP_OP_NAK, 1, opcode,
                            0, 0, 0, FTP_ERR_UNKNOWN_COMMAND)
        src = m.get_header()
        self._emit(self._mav.file_transfer_protocol_encode(
            0, src.srcSystem, src.srcComponent,
            list(reply.ljust(FTP_PAYLOAD_LEN, b"\0"))))
