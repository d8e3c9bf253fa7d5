# Section 4.3's speed remark: "setting a higher speed, e.g. four steps per cycle, made the task
# much easier, while a lower speed made it impossible".  Table 1's R&P ML=1 configuration (the
# playing task, no predator, 1000 learning cycles then a 1000-cycle test) with the mouse's top
# speed at 1, 2 (the paper's) and 4 steps per cycle, the light at 2; next to each, the
# scripted controller (a ceiling), random moves and the best constant move (floors; the move
# is the best of the 16 on three worlds seeded apart from the run's, under RP-play) and the
# tabular Q-learning peer over the same three light bits.
# RP-play judges the whole cycle, the light's move included (play_judge: cycle, docs/world.md).
# The world is the default one: a move turns first (45 deg a wheel step), then travels
# (kinematics: pivot); {kinematics: arc, wheel_base: 2.0} is the former world (docs/world.md).
name: speed
runs: 20
seed: 1
curve_bin: 10
defaults:
  architecture: play-cs
  policy: rewards-and-punishments
  cs: {global: {k: 6, tag_bits: 2, effector_bits: 4, motor_tag: false, population: 1000, life_tax: 0.001, message_list: 1}}
  world: {play_judge: cycle}
  phases:
    - {name: learn, cycles: 1000, learn: [global], rp: play, predator: never}
    - {name: test, cycles: 1000, test: true, rp: play, predator: never}
configs:
  - {name: speed-1, world: {mouse_speed: 1.0}}
  - {name: speed-2, world: {mouse_speed: 2.0}}
  - {name: speed-4, world: {mouse_speed: 4.0}}
  - {name: scripted-speed-1, architecture: scripted, world: {mouse_speed: 1.0}}
  - {name: scripted-speed-2, architecture: scripted, world: {mouse_speed: 2.0}}
  - {name: scripted-speed-4, architecture: scripted, world: {mouse_speed: 4.0}}
  - {name: random-speed-1, architecture: random, world: {mouse_speed: 1.0}}
  - {name: random-speed-2, architecture: random, world: {mouse_speed: 2.0}}
  - {name: random-speed-4, architecture: random, world: {mouse_speed: 4.0}}
  - {name: constant-speed-1, architecture: constant, world: {mouse_speed: 1.0}}
  - {name: constant-speed-2, architecture: constant, world: {mouse_speed: 2.0}}
  - {name: constant-speed-4, architecture: constant, world: {mouse_speed: 4.0}}
  - {name: q-learning-speed-1, architecture: q-learning-play, world: {mouse_speed: 1.0}}
  - {name: q-learning-speed-2, architecture: q-learning-play, world: {mouse_speed: 2.0}}
  - {name: q-learning-speed-4, architecture: q-learning-play, world: {mouse_speed: 4.0}}
