name: invL
description: >-
  Mirror image of L: a 600 mm x 600 mm box with the top-left 300 mm x 300 mm quadrant cut
  away, leaving a 300 mm wide bottom arm and right arm.
walls:
  outer:
    - [200, 200]
    - [800, 200]
    - [800, 800]
    - [500, 800]
    - [500, 500]
    - [200, 500]
    - [200, 200]
