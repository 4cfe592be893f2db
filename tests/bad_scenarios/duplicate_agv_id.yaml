# expect: fleet[1].id
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1}
  - {id: AGV1, at: J2}
