"""MAVLink over UDP (`mavlink+udp://`).

- `codec`: datagram bytes ⇄ frames, every rejection in one named counter (pure);
- `telemetry`: accepted messages to `Telemetry` and range sweeps, the NED-to-room maps (pure);
- `modes`: the autopilots (ArduPilot, PX4, generic): mode numbers, the control interface,
  the hand-over rule;
- `setpoints`: commands to velocity setpoints (eq. (1)), positions to external vision (pure);
- `params`: the link settings and the `mavlink+udp://HOST:PORT?...` URI;
- `adapter`: `MavlinkUdpLink`, the `DroneLink` (heartbeats, COMMAND_LONG/ACK, link loss).

Importing this package imports none of them.
"""
