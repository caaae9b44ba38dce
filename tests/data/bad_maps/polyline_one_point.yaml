size: [10, 10]
walls:
  - [[2, 2]]
