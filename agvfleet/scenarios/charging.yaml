# The paper-map floor with one AGV (AGV1) just above the charging threshold: a few
# tasks drain it below charge_below, so it must go to the charger C1 while the others
# take over the remaining tasks.
name: charging
seed: 4
until: 7200
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: P24, soc: 0.205}
  - {id: AGV2, at: J2, soc: 0.9}
  - {id: AGV3, at: J3, soc: 0.85}
tasks:
  - {id: T1, pickup: P24, dropoff: P12, release: 0, agv: AGV1}
  - {id: T2, pickup: P12, dropoff: P5, release: 20, agv: AGV1}
  - {id: T3, pickup: P9, dropoff: P1, release: 30}
  - {id: T4, pickup: P5, dropoff: P3, release: 60}
  - {id: T5, pickup: P2, dropoff: P16, release: 90}
  - {id: T6, pickup: P16, dropoff: P12, release: 120}
  - {id: T7, pickup: P3, dropoff: P24, release: 150}
  - {id: T8, pickup: P1, dropoff: P9, release: 180}
coordinator:
  policy: estimated
  estimator: kf
  charge_below: 0.20
