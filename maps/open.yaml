# An open 20 x 20 field: only the border.
size: [20, 20]
