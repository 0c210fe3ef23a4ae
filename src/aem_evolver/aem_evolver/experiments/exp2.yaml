# Exp-2 of Yamada's AEM-GA paper: the same square with 0 to 4 lamps, one class each.
name: exp2
description: >-
  Lamps in the empty square: {empty, 1-lamp}, +2-lamp, +3-lamp, +4-lamp, one class each.
  Paper: solved, with a higher GN than Exp-1.
sets:
  - environments: [empty, 1-lamp]
  - environments: [empty, 1-lamp, 2-lamp]
  - environments: [empty, 1-lamp, 2-lamp, 3-lamp]
  - environments: [empty, 1-lamp, 2-lamp, 3-lamp, 4-lamp]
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
