# The main job: Table 1's best row (rewards and punishments, ML=1) on the playing task, beside
# the random and Q-learning peers; a short real experiment.
name: demo
runs: 3
seed: 1
defaults:
  phases:
    - {name: learn, cycles: 1000, learn: [global], rp: play, predator: never}
    - {name: test, cycles: 500, test: true, rp: play, predator: never}
configs:
  - {name: rp-ml1, architecture: play-cs, cs: {global: {message_list: 1}}}
  - {name: random, architecture: random}
  - {name: q-learning, architecture: q-learning}
