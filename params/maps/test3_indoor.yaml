# Prior map of the simulator scene `test3_indoor` (460 x 260 cells at 0.05 m), made by
# swan sim --write-map test3_indoor DIR --resolution-m 0.05
image: test3_indoor.pgm
mode: trinary
resolution: 0.05
origin: [-11.5, -6.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
