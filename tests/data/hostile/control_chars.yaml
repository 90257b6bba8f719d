image: tiny.pgm
resolution: 0.5
origin: [0.0, -2.0, 0.0]
negate: "\e[31mred\nline"
occupied_thresh: 0.65
free_thresh: 0.196
