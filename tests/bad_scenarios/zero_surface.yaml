# expect: floor.arcs[0].surface
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 30, y: 0, kind: port}
  arcs:
    - {from: A, to: B, surface: 0}
fleet:
  - {id: AGV1, at: A}
