size: [10, 10]
blocks:
  - [0, 0, 2, "two"]
