# expect: floor.nodes[1].id
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: A, x: 30, y: 0, kind: port}
fleet:
  - {id: AGV1, at: A}
