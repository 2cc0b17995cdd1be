"""sim_bridge: a simulated drone that speaks MAVLink and the AR.Drone 2.0 protocol on the wire.

The map of the package (docs/sim_bridge.md tells the whole story):

- the simulated drone, pure (no sockets, no clock reads): `drone` (`SimDrone`, its
  `VehiclePhase` and `CommandOutcome`), `dynamics` (eq. 1), `world`, `sensors`,
  `range_sensor`, `camera`, `battery`, `disturbances`, `failsafe`, `truth`, `config` (the
  scenario's `[sim]` table), `fleet` (a scenario's `[[vehicles]]` in one shared world);
- the time: `clock` (real time or lockstep) and `runner` (the one timeline that steps the
  physics and pumps every adapter at its due time);
- the protocols, a folder each, the firmware's rules apart from the sockets:
  `mavlink/firmware` (decoding with the ground station's MAVLink codec, every rejection
  counted) + `mavlink/endpoint`; `ardrone/at_parser`, `ardrone/firmware`,
  `ardrone/video` + `ardrone/endpoint`; `protocols` (the registry, the `Endpoint` the runner
  drives, the camera's `VideoStream` advertisement) and `udp` (every endpoint's UDP socket);
- the other adapters: `camera_server` (MJPEG over HTTP), `truth_publisher` (zenoh);
- entry points: `__main__` (`python -m sim_bridge`) and `inprocess_link` (what
  `groundstation fly` assembles for `sim://`).
"""
