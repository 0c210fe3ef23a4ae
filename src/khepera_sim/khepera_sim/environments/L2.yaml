name: L2
description: >-
  Tall, thin L in a 500 mm x 700 mm box: a 200 mm high bottom arm and a 200 mm wide left arm
  700 mm tall (the L with other proportions).
walls:
  outer:
    - [250, 150]
    - [750, 150]
    - [750, 350]
    - [450, 350]
    - [450, 850]
    - [250, 850]
    - [250, 150]
