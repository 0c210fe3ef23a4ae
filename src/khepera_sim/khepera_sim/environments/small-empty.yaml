name: small-empty
description: >-
  Small empty square enclosure, 400 mm x 400 mm, centred in the world.
walls:
  outer: [[300, 300], [700, 300], [700, 700], [300, 700], [300, 300]]
