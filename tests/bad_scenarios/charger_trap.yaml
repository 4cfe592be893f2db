# expect: floor.nodes[C]
name: v35
floor:
  nodes:
    - {id: A, x: 0, y: 0, kind: port}
    - {id: B, x: 50, y: 0, kind: port}
    - {id: C, x: 0, y: 50, kind: charger}
  arcs:
    - {from: A, to: B}
    - {from: A, to: C, oneway: true}
fleet: [{id: X1, at: B, soc: 0.19}]
tasks:
  - {id: T1, pickup: A, dropoff: B, release: 10}
