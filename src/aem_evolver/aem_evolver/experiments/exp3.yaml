# Exp-3 of Yamada's AEM-GA paper: contours and lamps together, six classes.
name: exp3
description: >-
  Six environments (empty, 1-lamp, L, L-1-lamp, invT, invT-1-lamp), one class each.
  Paper: GN = 13.
sets:
  - name: six
    environments: [empty, 1-lamp, L, L-1-lamp, invT, invT-1-lamp]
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
