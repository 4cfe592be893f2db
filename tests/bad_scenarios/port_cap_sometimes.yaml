# expect: coordinator.port_cap
name: x
floor:
  layout: grid:3x3
fleet:
  - {id: AGV1, at: J0_0}
coordinator:
  port_cap: sometimes
