# expect: fleet.soc
name: x
floor:
  layout: paper-map
fleet:
  count: 2
  soc: [0.9, 0.3]
