name: invT
description: >-
  Inverted T: a 600 mm x 200 mm bottom bar with a 200 mm wide, 400 mm tall stem rising from
  its middle.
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
