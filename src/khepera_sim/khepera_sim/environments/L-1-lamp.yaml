name: L-1-lamp
description: >-
  The L enclosure with one strong lamp in the centre of its bottom-right arm; the inner
  corner shades part of the left arm.
walls:
  outer:
    - [200, 200]
    - [800, 200]
    - [800, 500]
    - [500, 500]
    - [500, 800]
    - [200, 800]
    - [200, 200]
lamps:
  - {position: [650, 350], range: 1500, strength: 450}
