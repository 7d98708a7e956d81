# The NXT study's A0 grid sheet (952.5 x 685.8 mm) with four corner markers, and the two
# 40 mm markers on the robot's top, 95 mm above the sheet (course report §1-2).
# Map frame: origin at the sheet's bottom-left corner, x right, y up (the study's plots).
dictionary: DICT_4X4_50
sheet_size_mm: [952.5, 685.8]
corner_markers: {0: [40, 40], 1: [40, 645.8], 2: [912.5, 645.8], 3: [912.5, 40]}  # centres, mm
corner_marker_length_mm: 60       # printed upright: top edge toward map +y
robot:
  origin_marker: 10               # on top of the axle centre
  front_marker: 11                # ahead of it on the robot's x axis
  marker_length_mm: 40
  origin_offset_mm: [0, 0]        # robot origin minus origin-marker centre; robot x = heading, y = left
  marker_height_mm: 95            # robot marker plane above the sheet
  front_offset_mm: [70, 0]        # front-marker centre minus origin-marker centre (for rendering)
  plate_size_mm: [150, 70]        # the robot's white top plate around the markers (for rendering)
