# expect: floor.nodes[0].kind
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: dock}
    - {id: B, x: 30, y: 0, kind: port}
fleet:
  - {id: AGV1, at: A}
