# Exp-1 of Yamada's AEM-GA paper: contours only, one class per environment.
# Each set adds environments to the previous one; the last is the twelve contours.
name: exp1
description: >-
  Contours without lamps: {empty, L}, +L2, +invL, +small-empty, and the twelve contours,
  one class each. Paper: solved "within few generations".
sets:
  - environments: [empty, L]
  - environments: [empty, L, L2]
  - environments: [empty, L, L2, invL]
  - environments: [empty, L, L2, invL, small-empty]
  - name: twelve-contours
    environments: [empty, L, L2, invL, small-empty, invT, T, U, cross, hexagon, trapezoid, Z]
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
