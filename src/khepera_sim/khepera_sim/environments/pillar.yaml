name: pillar
description: >-
  The empty 600 mm square with a 150 mm square pillar in its centre (an inner obstacle; not
  one of the twelve contours, since a wall follower on the outer wall never meets it).
walls:
  outer: [[200, 200], [800, 200], [800, 800], [200, 800], [200, 200]]
  obstacles:
    - [[425, 425], [575, 425], [575, 575], [425, 575], [425, 425]]
