# The paper's Experiment I set-up (Fig. "transportation floor"): three AGVs, each
# repeating one two-arc path ("single task means repeating the same path over and
# over again"): AGV1 n7 -> n9 -> n12 (arcs 79, 912), AGV2 n1 -> n4 -> n6 (arcs 14, 46),
# AGV3 n10 -> n11 -> n8 (arcs 1011, 118). Every task is pinned to its AGV; the empty
# drive back to the pickup is part of each repetition.
name: paper-fig
seed: 1
floor:
  layout: paper-fig
fleet:
  - {id: AGV1, at: n7, soc: 1.0}
  - {id: AGV2, at: n1, soc: 1.0}
  - {id: AGV3, at: n10, soc: 1.0}
tasks:
  - {id: A1-1, pickup: n7, dropoff: n12, release: 0, agv: AGV1}
  - {id: A1-2, pickup: n7, dropoff: n12, release: 30, agv: AGV1}
  - {id: A1-3, pickup: n7, dropoff: n12, release: 60, agv: AGV1}
  - {id: A1-4, pickup: n7, dropoff: n12, release: 90, agv: AGV1}
  - {id: A1-5, pickup: n7, dropoff: n12, release: 120, agv: AGV1}
  - {id: A1-6, pickup: n7, dropoff: n12, release: 150, agv: AGV1}
  - {id: A2-1, pickup: n1, dropoff: n6, release: 0, agv: AGV2}
  - {id: A2-2, pickup: n1, dropoff: n6, release: 30, agv: AGV2}
  - {id: A2-3, pickup: n1, dropoff: n6, release: 60, agv: AGV2}
  - {id: A2-4, pickup: n1, dropoff: n6, release: 90, agv: AGV2}
  - {id: A2-5, pickup: n1, dropoff: n6, release: 120, agv: AGV2}
  - {id: A2-6, pickup: n1, dropoff: n6, release: 150, agv: AGV2}
  - {id: A3-1, pickup: n10, dropoff: n8, release: 0, agv: AGV3}
  - {id: A3-2, pickup: n10, dropoff: n8, release: 30, agv: AGV3}
  - {id: A3-3, pickup: n10, dropoff: n8, release: 60, agv: AGV3}
  - {id: A3-4, pickup: n10, dropoff: n8, release: 90, agv: AGV3}
  - {id: A3-5, pickup: n10, dropoff: n8, release: 120, agv: AGV3}
  - {id: A3-6, pickup: n10, dropoff: n8, release: 150, agv: AGV3}
coordinator:
  policy: estimated
  estimator: kf
