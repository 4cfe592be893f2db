# The paper's introductory example (Fig. "example"): AGV6 must carry a load from port
# P4 to port H4. At full battery its best path is PATH#1 (P4-K1-X1-K2-H4), which crosses
# AGV3's PATH#3 (W2-X1-J1) at junction X1. After earlier tasks AGV6 is drained and
# slow: it would hold X1 while AGV3 needs it. With on-line estimates the coordinator
# gives T1 to the nearby, full AGV7 instead (from P3, over P4 and then PATH#1 or the
# detour PATH#2 P4-K3-K4-H4), which also avoids the conflict with AGV3.
#
# Warm-up tasks (pinned) let the estimators learn AGV6's slowness on PATH#1 arcs and
# AGV7's speed on PATH#2 before T1 and AGV3's task W2 -> J1 are released together.
# SoC values and release times are starting points: the NiMH plateau is flat, so the
# drained AGV must sit near the knee of the discharge curve to be clearly slower.
#
#        P3 --- K3 ----------- K4
#        |    /                  \
#        P4 - K1 ---- X1 ---- K2 - H4        PATH#1: P4 K1 X1 K2 H4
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
fleet:
  - {id: AGV6, at: P4, soc: 0.35}
  - {id: AGV7, at: P3, soc: 0.95}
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
  - {id: T3, pickup: W2, dropoff: J1, release: 182, agv: AGV3}
coordinator:
  policy: estimated
  estimator: kf
  reassign_margin: 0.10
  charge_below: 0.20
