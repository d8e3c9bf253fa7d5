# One CS-global on 4 workers in a 2x2 toroidal grid (paper 3.2.1: a ring of 4 here, since
# the wrap-around links coincide), 300 rules.
run: torus-2x2
output: out/deploy/torus-2x2
seed: 2
zenoh:
  base_port: 17440
environment: {kind: world}
architecture: monolithic
classifier_systems:
  global: {population: 300, workers: 4, topology: torus:2x2}
schedule:
  - {name: learn, cycles: 2000, learn: [global]}
  - {name: test, cycles: 1000, test: true}
