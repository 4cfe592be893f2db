# The paper-map floor changes mid-shift (Experiment IV's disruption): the smooth region
# becomes a slow zone, the P16 <-> P9 aisle is blocked, AGV2 breaks down, and the charger
# is out for a while. The coordinator is never told: it learns from the AGVs' reports
# (observed times, a refused arc, a fault, a charger that gave no current); events.csv
# shows what happened and what it believed.
name: disruption
seed: 2
until: 2700
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 1.0}
  - {id: AGV2, at: J2, soc: 0.8}
  - {id: AGV3, at: J3, soc: 0.6, tyre_wear: 0.1}
  - {id: AGV4, at: C1, soc: 0.45}
tasks:
  generator: {rate_per_hour: 150, until: 2700}
coordinator:
  policy: estimated
  estimator: kf-cusum
events:
  - {kind: slow, at: 900, until: 1500, region: smooth, factor: 3.0}
  - {kind: close, at: 1000, until: 1600, arcs: [[P16, P9], [P9, P16]]}
  - {kind: breakdown, at: 1100, agv: AGV2, repair_s: 400}
  - {kind: charger_out, at: 0, until: 1800, charger: C1}
