# expect: floor.nodes[0].id
name: t
floor:
  nodes:
    - {id: [1,2], x: 0, y: 0, kind: port}
    - {id: B, x: 50, y: 0, kind: port}
fleet: [{id: A1, at: B}]
