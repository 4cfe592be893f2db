# expect: coordinator.lane_factor
name: x
floor:
  layout: grid:3x3
fleet:
  - {id: AGV1, at: J0_0}
coordinator:
  lanes: alternating
  lane_factor: 1
