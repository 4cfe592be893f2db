# expect: tasks[0].load
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
tasks:
  - {id: T1, pickup: P5, dropoff: P16, load: 1.5}
