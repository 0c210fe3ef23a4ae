name: 3-lamp
description: >-
  The empty 600 mm square with the two right-half lamps of 2-lamp plus a third in the
  upper left.
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
lamps:
  - {position: [650, 650], range: 1500, strength: 450}
  - {position: [650, 350], range: 1500, strength: 450}
  - {position: [350, 650], range: 1500, strength: 450}
