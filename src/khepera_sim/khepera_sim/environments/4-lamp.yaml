name: 4-lamp
description: >-
  The empty 600 mm square with the three lamps of 3-lamp plus a fourth in the lower
  left: one lamp per quadrant.
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
lamps:
  - {position: [650, 650], range: 1500, strength: 450}
  - {position: [650, 350], range: 1500, strength: 450}
  - {position: [350, 650], range: 1500, strength: 450}
  - {position: [350, 350], range: 1500, strength: 450}
