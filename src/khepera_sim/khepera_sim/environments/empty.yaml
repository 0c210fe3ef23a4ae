name: empty
description: >-
  Empty square enclosure, 600 mm x 600 mm, centred in the 1 m x 1 m world.
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
