# expect: floor.arcs[0].length
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 30, y: 0, kind: port}
  arcs:
    - {from: A, to: B, length: -30}
fleet:
  - {id: AGV1, at: A}
