# expect: coordinator.charge_below
name: v21
until: 100
floor: {layout: paper-map}
fleet: [{id: A1, at: J1, soc: 0.96}]
tasks:
  - {id: T1, pickup: P5, dropoff: P12}
coordinator: {charge_below: 0.97}
