# expect: fleet[1].socc
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, socc: 0.8}
