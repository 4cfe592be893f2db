# expect: tasks.generator.load
name: x
floor:
  layout: paper-map
fleet:
  - {id: A, at: J1}
tasks:
  generator: {rate_per_hour: 10, until: 600, load: 1.5}
