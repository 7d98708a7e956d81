# The youBot study's table: a sheet with four corner markers in the arm's base frame (origin
# under the arm's first joint, x forward, y left) and one 30 mm marker on top of each block.
# A block has one marker: its heading is the marker's own x axis (course report §4).
dictionary: DICT_4X4_50
sheet_size_mm: [480, 760]
sheet_origin_mm: [110, -380]
corner_markers: {0: [140, -350], 1: [140, 350], 2: [560, 350], 3: [560, -350]}  # centres, mm
corner_marker_length_mm: 40
robot:
  origin_marker: 20               # the block's marker, centred on the block
  marker_length_mm: 30
  origin_offset_mm: [0, 0]
  marker_height_mm: 50            # top of the blocks above the table
  plate_size_mm: [40, 40]         # the block's top face
