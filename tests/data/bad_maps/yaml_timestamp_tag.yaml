size: [20, 20]
name: !!timestamp 2001-12-14
