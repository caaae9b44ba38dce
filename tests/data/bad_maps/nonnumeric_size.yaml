size: [ten, 10]
