name: L
description: >-
  L-shaped enclosure in a 600 mm x 600 mm box: the top-right 300 mm x 300 mm quadrant is
  cut away, leaving a 300 mm wide bottom arm and left arm.
walls:
  outer:
    - [200, 200]
    - [800, 200]
    - [800, 500]
    - [500, 500]
    - [500, 800]
    - [200, 800]
    - [200, 200]
