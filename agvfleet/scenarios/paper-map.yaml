# The floor of the paper's Experiment II (Arc516, Arc245, Arc912 and the free-ways
# that join them, one charger), four AGVs with mixed state of charge and random
# transport tasks between ports: Poisson arrivals at 120 per hour for 1800 s.
name: paper-map
seed: 2
until: 2400
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 1.0}
  - {id: AGV2, at: J2, soc: 0.8}
  - {id: AGV3, at: J3, soc: 0.6, tyre_wear: 0.1}
  - {id: AGV4, at: C1, soc: 0.45}
tasks:
  generator: {rate_per_hour: 120, until: 1800}
coordinator:
  policy: estimated
  estimator: kf
  reassign_margin: 0.10
  charge_below: 0.20
