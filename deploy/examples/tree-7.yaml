# One CS-global on 7 workers in a complete binary tree (fanout 2, depth 2), 700 rules.
run: tree-7
output: out/deploy/tree-7
seed: 3
zenoh:
  base_port: 17460
environment: {kind: world}
architecture: monolithic
classifier_systems:
  global: {population: 700, workers: 7, topology: tree:2}
schedule:
  - {name: learn, cycles: 2000, learn: [global]}
  - {name: test, cycles: 1000, test: true}
