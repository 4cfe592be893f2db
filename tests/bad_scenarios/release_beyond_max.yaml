# expect: tasks[0].release
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
tasks:
  - {id: T1, pickup: P5, dropoff: P16, release: 2.0e9}
