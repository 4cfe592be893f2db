# expect: until
name: x
until: 1.0e300
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
tasks:
  - {id: T1, pickup: P5, dropoff: P16}
