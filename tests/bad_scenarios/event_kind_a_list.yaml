# expect: events[0].kind
name: x
floor:
  layout: grid:3x3
fleet:
  - {id: AGV1, at: J0_0}
events:
  - {kind: [], at: 10, agv: AGV1, repair_s: 5}
