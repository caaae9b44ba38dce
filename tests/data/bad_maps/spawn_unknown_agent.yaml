size: [10, 10]
spawn:
  persuer: [[0, 0, 2, 2]]
