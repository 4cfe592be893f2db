# expect: fleet
name: x
floor:
  layout: paper-map
fleet: 3
