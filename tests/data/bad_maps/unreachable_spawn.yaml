size: [10, 10]
blocks:
  - [4, 0, 1, 10]
spawn:
  pursuer: [[0, 0, 2, 2]]
  evader: [[8, 8, 2, 2]]
