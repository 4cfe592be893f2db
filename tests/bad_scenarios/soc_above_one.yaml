# expect: fleet[0].soc
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 1.5}
