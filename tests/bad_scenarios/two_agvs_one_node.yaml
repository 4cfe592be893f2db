# expect: fleet[1].at
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
  - {id: AGV2, at: J1}
