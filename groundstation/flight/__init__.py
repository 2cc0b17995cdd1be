"""The flight core (docs/runtime.md), pure: no asyncio, no clock reads, no I/O library.

- `core`: `FlightCore`, the per-tick state machine (phases, safety overrides), with its
  inputs, outputs and tick snapshot in `tick_io` and its events in `events`;
- `navigator`: the map, the sensed obstacles (`obstacle_map`) and the designed paths;
- `estimator`: delayed tile fixes fused with telemetry velocities;
- `safety`: the reliability plan's rules as a per-tick verdict;
- `params`: the `[runtime]` sub-tables the core reads.
"""
