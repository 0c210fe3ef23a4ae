# Exp-4 of Yamada's AEM-GA paper: the six environments of Exp-3 in three classes, one per
# contour (a lamp does not change the class).
name: exp4
description: >-
  The six environments of Exp-3 in three classes: {empty, 1-lamp}, {L, L-1-lamp},
  {invT, invT-1-lamp}. Paper: GN = 15.
sets:
  - name: six-in-three-classes
    environments: [empty, 1-lamp, L, L-1-lamp, invT, invT-1-lamp]
    classes: [empty, empty, L, L, invT, invT]
ga:
  population_size: 50
  generations: 100
  elites: 1
  tournament_size: 2
  crossover_rate: 0.8
  mutation_rate: 0.05
episode:
  s_max: 2000
  home_radius: 0.1
sim:
  noise: true
trials: 20
padding: zeros
stop_on_success: false
