# The paper's experiment (section 4.1) in the room of room.yaml; written by scripts/make_room_map.py.
# start: pose (x, y, theta) of point C; goal: (x, y); obstacles: boxes (x_min, x_max, y_min, y_max)
# that exist only in the simulator's TRUE world (the robot's map does not have them).
map: room.yaml
start:
- -0.8
- 0.8
- 1.5707963267948966
goal:
- 4.0
- 3.0
obstacles:
- - 1.9
  - 2.3
  - 2.75
  - 3.35
