size: [10, -3]
