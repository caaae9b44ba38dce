size: [10, 10]
blocks:
  - [0, 0, 2, 2
  walls: x
