# expect: yaml
name: broken
floor: {layout: paper-map
fleet: []
