# The paper's introductory example (Fig. "example"): a load must go from port P4 to
# port H4. At full battery the best path is PATH#1 (P4-K1-X1-K2-H4), which crosses
# AGV3's PATH#3 (W2-X1-J1) at junction X1.
#
# AGV6 waits in the bay B6 beside P4 -- the nearest AGV -- but its battery is drained
# (SoC 0.06: the knee of the NiMH curve, about 2.3x slower than a full AGV). Its warm-up
# tasks over PATH#1 let the coordinator's estimators learn that. AGV7, full, waits at P3,
# 90 cm further away; its warm-ups run over PATH#2 (P3-K3-K4-H4).
#
# At t = 180 s T1 (P4 -> H4, unpinned) is released; at 190 s AGV3's pinned T3 (W2 -> J1).
#   --policy euclidean : T1 goes to AGV6 (nearest). Slow on PATH#1, it holds X1 when AGV3
#                        needs it, so AGV3 waits, and T1 ends late.
#   --policy estimated : T1 goes to AGV7 (estimated completion earlier despite the longer
#                        approach); it clears X1 quickly, AGV3 barely waits, T1 ends earlier.
#
#        P3 --- K3 ----------- K4
#        |    /                  \
#  B6 -- P4 - K1 ---- X1 ---- K2 - H4        PATH#1: P4 K1 X1 K2 H4
#                     |                       PATH#2: P4 K3 K4 H4
#              J1 ----+ (above), W2 (below)   PATH#3: W2 X1 J1
name: agv6-swap
seed: 7
until: 900
floor:
  nodes:
    - {id: P4, x: 0, y: 60, kind: port}
    - {id: H4, x: 200, y: 60, kind: port}
    - {id: W2, x: 100, y: 0, kind: port}
    - {id: J1, x: 100, y: 110, kind: port}
    - {id: P3, x: 0, y: 150, kind: port}
    - {id: K1, x: 50, y: 60, kind: junction}
    - {id: X1, x: 100, y: 60, kind: junction}
    - {id: K2, x: 150, y: 60, kind: junction}
    - {id: K3, x: 50, y: 150, kind: junction}
    - {id: K4, x: 160, y: 150, kind: junction}
    - {id: B6, x: -30, y: 60, kind: junction}   # a parking bay beside P4
  arcs:
    # PATH#1 (200 cm)
    - {from: P4, to: K1, region: path1}
    - {from: K1, to: X1, region: path1}
    - {from: X1, to: K2, region: path1}
    - {from: K2, to: H4, region: path1}
    # PATH#3 (AGV3), crossing PATH#1 at X1
    - {from: W2, to: X1, region: path3}
    - {from: X1, to: J1, region: path3}
    # PATH#2, the detour (about 312 cm from P4)
    - {from: P4, to: K3, region: path2}
    - {from: K3, to: K4, region: path2}
    - {from: K4, to: H4, region: path2}
    # AGV7's home port next to P4
    - {from: P3, to: P4}
    - {from: P3, to: K3}
    - {from: P4, to: B6}
fleet:
  - {id: AGV6, at: B6, soc: 0.06}
  - {id: AGV7, at: P3, soc: 1.0}
  - {id: AGV3, at: W2, soc: 0.9}
tasks:
  # AGV6 shuttles PATH#1 and ends back at P4
  - {id: W6-1, pickup: P4, dropoff: H4, release: 0, agv: AGV6}
  - {id: W6-2, pickup: H4, dropoff: P4, release: 25, agv: AGV6}
  - {id: W6-3, pickup: P4, dropoff: H4, release: 50, agv: AGV6}
  - {id: W6-4, pickup: H4, dropoff: P4, release: 75, agv: AGV6}
  # then AGV7 shuttles PATH#2 from its home port and ends back at P3
  - {id: W7-1, pickup: P3, dropoff: H4, release: 110, agv: AGV7}
  - {id: W7-2, pickup: H4, dropoff: P3, release: 135, agv: AGV7}
  # the key moment: T1 (unpinned) and AGV3's crossing task at the same time
  - {id: T1, pickup: P4, dropoff: H4, release: 180}
  - {id: T3, pickup: W2, dropoff: J1, release: 190, agv: AGV3}
coordinator:
  policy: estimated
  estimator: kf
  reassign_margin: 0.10
  charge_below: 0.20
