# Cut down from open-rmf/rmf_demos:rmf_demos_maps/maps/hotel/hotel.building.yaml@e1af33e0e8619a9417bf1d23c4c05246ea1d3802
# (Apache-2.0): the fiducials of L1 (the reference level) and L2, L1's measurement line, a
# few of L2's graph-0 lanes -- and L2's own measurement removed, as in maps whose upper
# levels are aligned to the reference level by fiducials only (traffic-editor's workflow).
# One vertex added: L2 "at_ref1" stands on L2's fiducial ref1.
coordinate_system: reference_image
levels:
  L1:
    elevation: 0
    fiducials:
      - [275.628, 469.551, ref3]
      - [274.934, 304.347, ref1]
      - [383.593, 367.916, ref2]
    lanes:
      - [2, 3, {bidirectional: [4, true], graph_idx: [2, 0]}]
    measurements:
      - [0, 1, {distance: [3, 3.4]}]
    vertices:
      - [403.349, 408.257, 0, ""]
      - [403.379, 469.32, 0, ""]
      - [300.0, 300.0, 0, L1_a]
      - [350.0, 300.0, 0, L1_b]
  L2:
    elevation: 10
    fiducials:
      - [267.782, 249.95, ref1]
      - [374.242, 313.697, ref2]
      - [268.411, 414.958, ref3]
    lanes:
      - [0, 1, {bidirectional: [4, true], graph_idx: [2, 0]}]
      - [1, 2, {bidirectional: [4, true], graph_idx: [2, 0]}]
      - [2, 3, {bidirectional: [4, true], graph_idx: [2, 0]}]
      - [0, 4, {bidirectional: [4, true], graph_idx: [2, 0]}]
      - [4, 5, {bidirectional: [4, true], graph_idx: [2, 0]}]
      - [1, 6, {bidirectional: [4, true], graph_idx: [2, 0]}]
    vertices:
      - [245.939, 334.408, 0, ""]
      - [246.393, 264.197, 0, ""]
      - [246.923, 182.165, 0, ""]
      - [247.477, 96.538, 0, L2_room1]
      - [245.28, 436.299, 0, ""]
      - [244.657, 533.955, 0, L2_hall]
      - [267.782, 249.95, 0, at_ref1]
lifts: {}
name: hotel
