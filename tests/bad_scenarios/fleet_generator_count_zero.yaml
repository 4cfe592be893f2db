# expect: fleet.count
name: x
floor:
  layout: paper-map
fleet:
  count: 0
  soc: [0.5, 1.0]
