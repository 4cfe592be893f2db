# expect: coordinator.dwell
name: x
floor:
  layout: grid:3x3
fleet:
  - {id: AGV1, at: J0_0}
coordinator:
  dwell: centre
