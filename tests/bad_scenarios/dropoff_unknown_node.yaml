# expect: tasks[0].dropoff
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, soc: 0.8}
tasks:
  - {id: T1, pickup: P5, dropoff: P77}
