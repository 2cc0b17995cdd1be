"""The emulator's AR.Drone 2.0: `at_parser` (AT datagrams in), `firmware` (the rules, no
sockets), `video` (H.264 in PaVE on TCP), `endpoint` (the drone's ports and the command
line's `--protocol ardrone`)."""
