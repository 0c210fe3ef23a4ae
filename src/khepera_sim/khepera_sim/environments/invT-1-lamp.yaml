name: invT-1-lamp
description: >-
  The invT enclosure with one strong lamp in its stem, 200 mm above the bottom bar; the
  ends of the bar are partly in its shadow.
walls:
  outer:
    - [200, 200]
    - [800, 200]
    - [800, 400]
    - [600, 400]
    - [600, 800]
    - [400, 800]
    - [400, 400]
    - [200, 400]
    - [200, 200]
lamps:
  - {position: [500, 600], range: 1500, strength: 450}
