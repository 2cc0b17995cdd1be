"""The flight runtime (docs/runtime.md), one piece per module:

- `flight_loop`: `FlightRuntime`, the asyncio loop: the 15 Hz tick on absolute deadlines,
  the pumps and mailboxes (`mailbox`), the localization worker, the bus and the log;
- `mission`: `Mission`, the pure per-tick flight logic (phases, safety overrides), with its
  inputs and outputs in `tick_io`;
- `navigator`: the map, the sensed obstacles (`obstacle_map`) and the designed paths;
- `estimator`: delayed tile fixes fused with telemetry velocities;
- `safety`: the reliability plan's rules as a per-tick verdict;
- `params` and `setup`: the `[runtime]` tables and a flight's whole configuration;
- `flight_log`, `records`, `summary`, `tick_stats`: the flight log and what is read from it.
"""
