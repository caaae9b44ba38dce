a: &a [1, *a]
size: [20, 20]
