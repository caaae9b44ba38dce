size: [20, 20]
name: "two\nlines"
