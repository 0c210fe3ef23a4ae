name: hexagon
description: >-
  Regular hexagon with a flat bottom, circumradius 300 mm (600 mm corner to corner, 519.6 mm
  flat to flat, 300 mm sides).
walls:
  outer:
    - [350, 240.2]
    - [650, 240.2]
    - [800, 500]
    - [650, 759.8]
    - [350, 759.8]
    - [200, 500]
    - [350, 240.2]
