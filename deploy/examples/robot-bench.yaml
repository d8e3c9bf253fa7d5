# Section 6 as a fleet: one CS-global of 300 rules on 2 workers learns to approach the lamp,
# driving the bench AutoNoMouse through the robot bridge (serial protocol on a pseudo-terminal)
# instead of the simulated world.  The coordinators see the world service's interface and do
# not know the difference (docs/robot.md, "The bridge as the fleet's environment").
# For the real robot: port: /dev/ttyUSB0 (or socket://host:port) and no lesion.
run: robot-bench
output: out/deploy/robot-bench
replications: 1
seed: 1
curve_bin: 20
zenoh:
  base_port: 17480          # launcher 17480, environment 17481, coordinator 17482, workers ...
environment:
  kind: robot-bridge
  port: bench               # the environment service starts a bench robot on a pty
  parameters:
    trainer: result         # reward-the-result (or intention), section 6.3
    lesion: none            # bench only: none, noise, inverted-eyes, blind-eye, bad-motors
architecture: monolithic
classifier_systems:
  global: {population: 300, message_list: 1, workers: 2, topology: tree:2}
schedule:
  - {name: learn, cycles: 600, learn: [global], rp: global}
  - {name: test, cycles: 200, test: true, rp: global}
