"""Scenario text shared by the tests of the emulated room: a 3.5 m square room with its
mission, and a moving box that crosses it."""

SQUARE_ROOM = """
name = "{name}"
[room]
x_min_m = 0.0
x_max_m = 3.5
y_min_m = 0.0
y_max_m = 3.5
[mission]
start = [0.5, 0.5]
goal = [3.0, 3.0]
"""

# A 0.2 m box walking north across x = 1.5 at 0.5 m/s from t = 1 s: its centre is at
# y = 1.75, straight ahead of a drone at (0.5, 1.75) facing +x, at t = 1 + 1.45 / 0.5 = 3.9 s.
CROSSING_BOX = """
[[moving_obstacles]]
path = [[1.5, 0.3], [1.5, 3.2]]
width_m = 0.2
depth_m = 0.2
speed_mps = 0.5
start_s = 1.0
"""
