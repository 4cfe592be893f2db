# expect: tasks.list[0].id
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, soc: 0.8}
tasks:
  generator: {rate_per_hour: 60, until: 600}
  list:
    - {id: G1, pickup: P5, dropoff: P16}
