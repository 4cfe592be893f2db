# expect: fleet.count
name: x
floor:
  layout: grid:2x3
fleet:
  count: 7
