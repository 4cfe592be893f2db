# A 6 x 6 lattice (50 cm arcs, surfaces by quadrant) with eight generated AGVs of
# random state of charge and random tasks at 200 per hour for 1800 s: a small
# scale test of assignment, traffic and estimation together.
name: grid-small
seed: 3
until: 2400
floor:
  layout: grid:6x6
fleet:
  count: 8
  soc: [0.3, 1.0]
tasks:
  generator: {rate_per_hour: 200, until: 1800}
coordinator:
  policy: estimated
  estimator: kf
