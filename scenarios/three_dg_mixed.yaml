# yaml-language-server: $schema=../docs/scenario.schema.json
#
# The 3-DG microgrid of Duan et al., section IV-A, with MIXED primary controllers: DG1 and
# DG2 run the proposed consensus + feedback-linearization controller (Table I gains), DG3 runs
# the conventional cascaded PI (Table II gains, feed-forward 0.95 as in three_dg_pi.yaml).
# three_dg.yaml with one section added: `controllers`, a group of DGs with their own
# controller. The consensus term then couples DG1 and DG2 only: a link with DG3, which does
# not run consensus_fbl, carries no primary-consensus weight.
#
# NOT from the paper (flagged):
#   * THE MIX itself: the paper runs one controller on every DG; this file shows how a
#     scenario gives a group of DGs its own controller (e.g. a conventional unit beside
#     consensus ones).
#   * everything else as three_dg.yaml (whose header cites the paper's tables) and
#     three_dg_pi.yaml (the PI gains, the feed-forward 0.95, the per-unit base).
schema_version: 1
name: three_dg_mixed
description: >
  Duan et al. 3-DG meshed microgrid (Table I), DG1-DG2 with the proposed consensus +
  feedback-linearization control, DG3 with the cascaded PI (Table II); load 1 steps
  0.51 -> 0.61 pu at 0.5 s. The mix is not from the paper.

base:
  s_base: 10 kVA          # NOT from the paper
  v_ll_rms: 380 V         # NOT from the paper
  f_nominal: 60 Hz        # Table I: omega_n = 377 rad/s

simulation:
  horizon: 2.5 s
  T_s: 100 us
  output_stride: 10       # NOT from the paper: store every 1 ms
  model: averaged

dgs:
  - id: DG1
    bus: B1
    filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}
    P_max: 0.9
    V_set: 1.0
  - id: DG2
    bus: B2
    filter: {r: 0.51 ohm, L: 4.20 mH, C: 20 uF}
    P_max: 0.8
    V_set: 1.0
  - id: DG3
    bus: B3
    filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}
    P_max: 1.0
    V_set: 1.0

buses:
  - id: B1
    load: {model: constant_impedance, P: 0.51}
  - id: B2
    load: {model: constant_impedance, P: 0.51}
  - id: B3
    load: {model: constant_impedance, P: 0.60}

lines:
  - {id: L12, from: B1, to: B2, r: 0.151 ohm, L: 0.42 mH}
  - {id: L23, from: B2, to: B3, r: 0.152 ohm, L: 0.41 mH}
  - {id: L31, from: B3, to: B1, r: 0.154 ohm, L: 0.414 mH}

controller:
  kind: consensus_fbl
  K_v: 250
  K_i: 25
  a_ij: 0.7

controllers:
  - name: conventional
    dgs: [DG3]
    controller:
      kind: pi
      voltage: {kp: 0.50, ki: 10.0}   # Table II
      current: {kp: 1.00, ki: 25.0}   # Table II
      gain_units: pu
      feedforward: 0.95               # NOT from the paper: as three_dg_pi.yaml
      decoupling: true

secondary:
  update: {policy: on_events}
  slack: auto

events:
  - {kind: load_step, time: 0.5 s, bus: B1, P: 0.61}

outputs:
  figures: [overview]

# NOT from the paper: the paper asks whether the transient line currents "might trigger false
# protection" but gives no settings. These are common practice, stated in docs/protection.md:
# phase overcurrent on every line, IEC standard inverse, pickup 1.25 pu of I_base (125 % of
# one DG's rated current), TMS 0.1, high-set instantaneous element at 2 pu; the DGs' voltage
# ride-through at the IEEE Std 1547-2018 Category II default trip settings. The relays report
# when they would operate; they do not open anything.
protection:
  relays:
    - {kind: overcurrent, line: all, curve: standard_inverse, pickup: 1.25, time_multiplier: 0.1, instantaneous: 2.0}
    - {kind: voltage_ride_through, dg: all}
