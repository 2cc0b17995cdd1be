"""The emulator's MAVLink 2 vehicle: `firmware` (the rules, no sockets; datagrams decoded by
the ground station's codec with the vehicle's settings), `endpoint` (its UDP port and the
command line's `--protocol mavlink`)."""
