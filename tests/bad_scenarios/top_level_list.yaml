# expect: top-level
- name: x
- floor: {layout: paper-map}
