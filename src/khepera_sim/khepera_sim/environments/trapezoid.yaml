name: trapezoid
description: >-
  Isosceles trapezoid, 500 mm tall, 600 mm wide at the bottom and 300 mm at the top.
walls:
  outer:
    - [200, 250]
    - [800, 250]
    - [650, 750]
    - [350, 750]
    - [200, 250]
