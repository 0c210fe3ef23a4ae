name: 2-lamp
description: >-
  The empty 600 mm square with two strong lamps in the right half (upper and lower).
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
lamps:
  - {position: [650, 650], range: 1500, strength: 450}
  - {position: [650, 350], range: 1500, strength: 450}
