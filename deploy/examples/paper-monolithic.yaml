# The paper's monolithic setup (section 4.4, Table 3; section 6: "300 classifiers on a
# three-transputer configuration"): one CS-global of 300 rules in 3 partitions, the
# coordinator (the MLprocess) holding one of them and 2 worker processes the others, each
# answering it directly (star); the simulated world as a service, on this machine.  The
# coordinator runs inside the launcher, next to the experiment's loop (coordinator:
# launcher: one round trip fewer per cycle; `coordinator: process` gives it its own process).
run: paper-monolithic
output: out/deploy/paper-monolithic
replications: 1
seed: 1
curve_bin: 50
hosts:
  local: {address: 127.0.0.1}
zenoh:
  base_port: 17400          # launcher 17400, environment 17401, workers 17402, 17403
environment:
  kind: world
  host: local
  parameters: {}            # WorldConfig fields (docs/world.md); the schedule sets the predator
architecture: monolithic
policy: rewards-and-punishments
classifier_systems:
  global:
    population: 300
    message_list: 1
    workers: 3
    coordinator_slice: true
    coordinator: launcher
    topology: star
    host: local
schedule:
  - {name: learn, cycles: 15000, learn: [global], rp: global}
  - {name: test, cycles: 1000, test: true, rp: global}
