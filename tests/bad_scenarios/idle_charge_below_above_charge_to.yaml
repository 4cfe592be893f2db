# expect: coordinator.idle_charge_below
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, soc: 0.8}
coordinator:
  idle_charge_below: 0.99
