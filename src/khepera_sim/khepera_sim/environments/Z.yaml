name: Z
description: >-
  Z: a bottom bar (x 250-800 mm) and a top bar (x 200-750 mm), each 150 mm high, joined by a
  45-degree diagonal stroke 300 mm wide horizontally (212 mm across).
walls:
  outer:
    - [250, 250]
    - [800, 250]
    - [800, 400]
    - [550, 400]
    - [750, 600]
    - [750, 750]
    - [200, 750]
    - [200, 600]
    - [450, 600]
    - [250, 400]
    - [250, 250]
