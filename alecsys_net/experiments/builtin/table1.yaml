# Table 1, Table 2 and Fig. 12 of the paper: the playing task (no predator), one CS with the
# sensor message of Fig. 11a and the motor message of Fig. 7; message-list length 1, 2, 4, 8;
# rewards and punishments (+10/-15) against only rewards (+10/0).
# 1000 learning cycles, then a 1000-cycle test session with learning off; 20 runs each.
# Floors: random moves and the best constant move; peer: tabular Q-learning over the same
# three light bits as the CS.
# The CS is the profile's play-cs (experiments.agents.DEFAULT_PARAMS["play-cs"]: k = 6 with 2
# tag bits, 1000 rules, life tax 0.001, every winner proposes a move, motor_tag: false: the
# tags only record whether a posted message caused the action, section 4.5), chosen on tuning
# seeds 1000-1003 (docs/experiments.md, "Table 1's play-cs"); each row sets its message list.
name: table1
runs: 20
seed: 1
curve_bin: 10
# `--profile tuned` judges RP-play by the mouse's own approach (`play_judge: approach`, the
# light's move not counted) and adds covering (docs/experiments.md).
defaults:
  architecture: play-cs
  tuned: {world: {play_judge: approach}}
  phases:
    - {name: learn, cycles: 1000, learn: [global], rp: play, predator: never}
    - {name: test, cycles: 1000, test: true, rp: play, predator: never}
configs:
  - {name: rp-ml1, policy: rewards-and-punishments, cs: {global: {message_list: 1}}}
  - {name: rp-ml2, policy: rewards-and-punishments, cs: {global: {message_list: 2}}}
  - {name: rp-ml4, policy: rewards-and-punishments, cs: {global: {message_list: 4}}}
  - {name: rp-ml8, policy: rewards-and-punishments, cs: {global: {message_list: 8}}}
  - {name: or-ml1, policy: only-rewards, cs: {global: {message_list: 1}}}
  - {name: or-ml2, policy: only-rewards, cs: {global: {message_list: 2}}}
  - {name: or-ml4, policy: only-rewards, cs: {global: {message_list: 4}}}
  - {name: or-ml8, policy: only-rewards, cs: {global: {message_list: 8}}}
  - {name: random, architecture: random}
  - {name: constant, architecture: constant}
  - {name: q-learning, architecture: q-learning-play}
