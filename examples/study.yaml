# A small comparison: L-SHADE against the paper's SaDE on two scenarios, three seeds
# each, with the same budget of evaluations.  swarmplan study examples/study.yaml -o study-out
name: L-SHADE vs SaDE, 6,000 evaluations
scenarios:
  - builtin              # the paper lake (the built-in example)
  - crossing_fast.json   # relative to this file
seeds: [1, 2, 3]
options:                 # every run
  max_evaluations: 6000
grid:                    # every combination is a cell
  algorithm: [lshade, sade]
