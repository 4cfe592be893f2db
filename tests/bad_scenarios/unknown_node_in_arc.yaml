# expect: floor.arcs[1].to
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 30, y: 0, kind: port}
  arcs:
    - {from: A, to: B}
    - {from: B, to: C}
fleet:
  - {id: AGV1, at: A}
