name: T
description: >-
  T: a 300 mm wide, 350 mm tall stem at the bottom under a 600 mm x 250 mm top bar.
walls:
  outer:
    - [350, 200]
    - [650, 200]
    - [650, 550]
    - [800, 550]
    - [800, 800]
    - [200, 800]
    - [200, 550]
    - [350, 550]
    - [350, 200]
