# expect: floor.nodes[0].id
name: t
floor:
  nodes:
    - {id: yes, x: 0, y: 0, kind: port}
    - {id: B, x: 50, y: 0, kind: port}
  arcs: [{from: yes, to: B}]
fleet: [{id: A1, at: B}]
