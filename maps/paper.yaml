# The paper's map: four solid 5 x 5 blocks in a closed 20 x 20 square.
size: [20, 20]
blocks:
  - [0, 0, 5, 5]
  - [0, 10, 5, 5]
  - [10, 0, 5, 5]
  - [10, 10, 5, 5]
