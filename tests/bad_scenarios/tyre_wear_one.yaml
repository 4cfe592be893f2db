# expect: fleet[0].tyre_wear
name: x
floor:
  layout: paper-map
fleet:
  - {id: AGV1, at: J1, tyre_wear: 1.0}
