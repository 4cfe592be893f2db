# expect: fleet[1].soc
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.5}
  - {id: AGV2, at: J2, soc: -0.1}
