# expect: coordinator.load_s
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
tasks:
  - {id: T1, pickup: P5, dropoff: P16}
coordinator: {load_s: 1.0e12}
