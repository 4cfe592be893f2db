# expect: floor.nodes[S]
name: v34
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 50, y: 0, kind: port}
    - {id: S, x: 0, y: 50, kind: junction}
  arcs:
    - {from: A, to: B}
    - {from: A, to: S, oneway: true}
fleet: [{id: X1, at: A}, {id: X2, at: B}]
tasks:
  - {id: T1, pickup: B, dropoff: A, release: 1, agv: X2}
  - {id: T2, pickup: A, dropoff: B, release: 30, agv: X1}
