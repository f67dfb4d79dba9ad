# expect: path=dgs[1].source line=8 msg=needs its 'machine' data
schema_version: 1
name: broken
base: {s_base: 10 kVA, v_ll_rms: 380 V}
simulation: {horizon: 1 s, T_s: 100 us}
dgs:
  - {id: DG1, bus: B1, P_max: 0.9, filter: {r: 0.5 ohm, L: 4.21 mH, C: 20 uF}}
  - {id: DG2, bus: B2, source: synchronous_generator, P_max: 0.8, filter: {r: 0.51 ohm, L: 4.2 mH, C: 20 uF}}
  - {id: DG3, bus: B3, P_max: 1.0, filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}
buses:
  - {id: B1, load: {P: 0.51}}
  - {id: B2, load: {P: 0.51}}
  - {id: B3, load: {P: 0.6}}
lines:
  - {id: L12, from: B1, to: B2, r: 0.151 ohm, L: 0.42 mH}
  - {id: L23, from: B2, to: B3, r: 0.152 ohm, L: 0.41 mH}
  - {id: L31, from: B3, to: B1, r: 0.154 ohm, L: 0.414 mH}
controller: {kind: consensus_fbl, K_v: 250, K_i: 25, a_ij: 0.7}
secondary: {update: {policy: on_events}, slack: auto}
events:
  - {kind: load_step, time: 0.5 s, bus: B1, P: 0.61}
