# expect: coordinator.estimator_params
name: bad-params
floor: {layout: paper-map}
fleet: [{id: AGV1, at: J1}]
tasks: [{id: T1, pickup: P5, dropoff: P16}]
coordinator: {policy: estimated, estimator: kf, estimator_params: {window: 5}}
