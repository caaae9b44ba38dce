# ROS map_server map: two rooms above a hall, 10 m x 8 m at 5 cm per pixel.
image: floorplan.pgm
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
