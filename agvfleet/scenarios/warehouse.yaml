# The MovingAI warehouse map (warehouse-10-20-10-2-1: 161 x 63 cells, 5,699 free, 1 m cells;
# shelf blocks 10 x 2 with one-cell aisles), shipped in agvfleet/floors/. 100 AGVs, 200
# pick/drop ports spread over the cells beside the shelves, 6 chargers, and more tasks than
# the fleet can serve: every AGV busy. Experiment V runs it at 50 to 1,000 AGVs. The PIBT
# rule's fields follow alternating one-way lanes (soft: every aisle stays two-way).
name: warehouse
seed: 1
until: 600
floor: {file: warehouse-10-20-10-2-1.map, format: movingai, cell_cm: 100, ports: 200, chargers: 6}
fleet: {count: 100, soc: [0.5, 1.0]}
tasks:
  generator: {rate_per_hour: 3000, until: 600}
coordinator:
  policy: estimated
  estimator: kf
  charge_below: 0.05
  lanes: alternating
