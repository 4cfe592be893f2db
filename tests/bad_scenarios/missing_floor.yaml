# expect: floor
name: x
fleet:
  - {id: AGV1, at: J1, soc: 0.9}
  - {id: AGV2, at: J2, soc: 0.8}
