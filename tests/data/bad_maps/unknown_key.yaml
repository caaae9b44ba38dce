size: [10, 10]
bloks:
  - [0, 0, 2, 2]
