# expect: floor.nodes[B]
name: x
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 30, y: 0, kind: port}
  arcs:
    - {from: A, to: B, oneway: true}
fleet:
  - {id: AGV1, at: A}
tasks:
  - {id: T1, pickup: A, dropoff: B}
