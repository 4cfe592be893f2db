# expect: floor.nodes[C]
name: v31
until: 300
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 50, y: 0, kind: port}
    - {id: C, x: 0, y: 50, kind: charger}
  arcs:
    - {from: A, to: B}
    - {from: C, to: A, oneway: true}
fleet: [{id: X1, at: B, soc: 0.15}]
tasks:
  - {id: T1, pickup: A, dropoff: B, release: 5}
