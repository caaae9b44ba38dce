image: ../../../maps/floorplan.pgm
resolution: 0.05
origin: [0, 0, 0]
occupied_thresh: 0.2
free_thresh: 0.6
