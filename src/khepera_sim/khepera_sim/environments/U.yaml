name: U
description: >-
  U: a 600 mm x 500 mm box with a 200 mm wide, 300 mm deep notch cut down from the middle of
  its top edge, leaving two 200 mm wide arms.
walls:
  outer:
    - [200, 250]
    - [800, 250]
    - [800, 750]
    - [600, 750]
    - [600, 450]
    - [400, 450]
    - [400, 750]
    - [200, 750]
    - [200, 250]
