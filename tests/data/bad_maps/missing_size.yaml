blocks:
  - [0, 0, 2, 2]
