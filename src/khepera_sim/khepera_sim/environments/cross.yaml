name: cross
description: >-
  Plus-shaped cross, 600 mm x 600 mm, with four 250 mm wide arms 175 mm long.
walls:
  outer:
    - [375, 200]
    - [625, 200]
    - [625, 375]
    - [800, 375]
    - [800, 625]
    - [625, 625]
    - [625, 800]
    - [375, 800]
    - [375, 625]
    - [200, 625]
    - [200, 375]
    - [375, 375]
    - [375, 200]
