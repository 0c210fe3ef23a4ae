name: 1-lamp
description: >-
  The empty 600 mm square with one strong lamp in the upper right, sensed everywhere.
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
lamps:
  - {position: [650, 650], range: 1500, strength: 450}
