# expect: coordinator.reassign_margin
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, soc: 0.8}
coordinator:
  reassign_margin: 1000
