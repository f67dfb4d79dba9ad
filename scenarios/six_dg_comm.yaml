# yaml-language-server: $schema=../docs/scenario.schema.json
#
# The 6-DG microgrid of Duan et al. (six_dg_inverter.yaml) under communication and plug-and-play
# events (NOT from the paper, which leaves "cyber uncertainties" to future work): the link
# DG1-DG2 fails at 0.8 s and is restored at 2.2 s; DG4 leaves the network and the
# communication graph at 1.2 s and joins again at 1.8 s; every link delays the neighbours'
# errors by 0.2 ms (2 control samples), the DG3-DG6 link by 1 ms; the paper's load step and
# ramp stay. Packet loss is not modelled yet (docs/communication.md).
#
# The base scenario, six_dg_inverter.yaml:
#
# Where every value comes from:
#   lines r_l, L_l ............... Table IV (r_l12, r_l23, r_l31, r_l41, r_l52, r_l63; the
#                                  topology of Fig 6 as the line names give it: a 1-2-3 mesh
#                                  with DG4, DG5, DG6 on spurs from buses 1, 2, 3)
#   filters of DG1..DG3 .......... Table I ("the rest of system settings are same")
#   K_v = 250, K_i = 25, T_s ..... Table I
#   P_max 1/0.8/0.8/0.6/0.6/0.2 .. section IV-B text
#   load 1: 0.75 -> 0.85 pu step at 0.5 s ..... section IV-B text
#   load 2: 0.52 -> 0.60 pu ramp 1.5 s to 2.5 s  section IV-B text
#   secondary control every 0.2 s ............. section IV-B text
#
# NOT from the paper (flagged):
#   * loads 3-6 (0.55, 0.40, 0.40, 0.15 pu): the paper shows them only as curves in Fig 7;
#     chosen so the utilization level stays near 0.7 and DG6's small share is realistic.
#   * filters of DG4, DG5, DG6: Table I gives three; DG4, DG5, DG6 reuse those of DG1, DG2,
#     DG3.
#   * DG6 is a synchronous generator (genset with governor, AVR/exciter, PSS) in the paper.
#     DG6 is an INVERTER DG here, like the others (six_dg.yaml has the genset; this study of
#     the communication is of the inverter-only system).
#   * the paper's 6-DG model is switch-level (PWM); this scenario uses the averaged model.
#   * horizon 3.0 s: the paper's figures are not legible enough to read it; 3.0 s covers the
#     ramp's end at 2.5 s with 0.5 s to settle.
#   * the per-unit base (10 kVA, 380 V), load model (constant_impedance, Q = 0), the
#     communication graph (the line graph), a_ij = 0.7, the open points of eq (14)/(17) and
#     the secondary-control settings other than the period: as in three_dg.yaml.
schema_version: 1
name: six_dg_comm
description: >
  six_dg.yaml with delayed links (0.2 ms, DG3-DG6 1 ms), a communication link failure
  (DG1-DG2, 0.8 s to 2.2 s) and DG4 leaving (1.2 s) and joining again (1.8 s): the consensus
  layers on the graph that is left. The secondary consensus runs explicitly in time (2 ms
  iterations for 150 ms per update) over links that delay its messages by 5 ms and lose 5 %
  of them (bursts on DG3-DG6).

base:
  s_base: 10 kVA          # NOT from the paper
  v_ll_rms: 380 V         # NOT from the paper
  f_nominal: 60 Hz        # Table I: omega_n = 377 rad/s

simulation:
  horizon: 3.0 s          # NOT from the paper
  T_s: 100 us
  output_stride: 10       # NOT from the paper
  model: averaged         # the paper's 6-DG case is switch-level

dgs:
  - {id: DG1, bus: B1, P_max: 1.0, filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}}
  - {id: DG2, bus: B2, P_max: 0.8, filter: {r: 0.51 ohm, L: 4.20 mH, C: 20 uF}}
  - {id: DG3, bus: B3, P_max: 0.8, filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}
  - {id: DG4, bus: B4, P_max: 0.6, filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}}   # filter NOT from the paper
  - {id: DG5, bus: B5, P_max: 0.6, filter: {r: 0.51 ohm, L: 4.20 mH, C: 20 uF}}   # filter NOT from the paper
  # DG6 is a synchronous generator in the paper; an inverter DG here (NOT from the paper).
  - {id: DG6, bus: B6, P_max: 0.2, source: inverter, filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}

buses:
  - {id: B1, load: {P: 0.75}}
  - {id: B2, load: {P: 0.52}}
  - {id: B3, load: {P: 0.55}}   # NOT from the paper
  - {id: B4, load: {P: 0.40}}   # NOT from the paper
  - {id: B5, load: {P: 0.40}}   # NOT from the paper
  - {id: B6, load: {P: 0.15}}   # NOT from the paper

lines:
  - {id: L12, from: B1, to: B2, r: 0.15 ohm, L: 0.42 mH}
  - {id: L23, from: B2, to: B3, r: 0.16 ohm, L: 0.35 mH}
  - {id: L31, from: B3, to: B1, r: 0.14 ohm, L: 0.30 mH}
  - {id: L41, from: B4, to: B1, r: 0.17 ohm, L: 0.45 mH}
  - {id: L52, from: B5, to: B2, r: 0.10 ohm, L: 0.40 mH}
  - {id: L63, from: B6, to: B3, r: 0.20 ohm, L: 0.41 mH}

controller:
  kind: consensus_fbl
  K_v: 250
  K_i: 25
  a_ij: 0.7               # NOT from the paper for this case

# NOT from the paper: transport delays on the primary consensus term (docs/communication.md).
# 0.2 ms is a switched-Ethernet hop with its stack; the 1 ms link stands for a slower radio.
# The links are those of the line graph, as in six_dg.yaml.
communication:
  delay: 0.2 ms
  edges:
    - {from: DG1, to: DG2}
    - {from: DG2, to: DG3}
    - {from: DG3, to: DG1}
    - {from: DG4, to: DG1}
    - {from: DG5, to: DG2}
    - {from: DG6, to: DG3, delay: 1 ms}

  loss: {model: bernoulli, p: 0.01}   # NOT from the paper: 1 % of the primary messages lost
  on_loss: hold           # a receiver uses the last message it got
  seed: 1                 # draws of the packet losses (primary and secondary)

secondary:
  update: {policy: periodic, period: 0.2 s}
  slack: auto
  delay: 150 ms           # NOT from the paper: each update iterates for 150 ms
  consensus:              # explicit in time, NOT from the paper
    iteration_period: 2 ms
    step: 0.5             # mu_max(I - W) = 1.08 halved: below the Levin-May bound 0.618 for d = 2
    delay: 5 ms           # a message is used two iterations after it was sent
    loss: {model: bernoulli, p: 0.05}
    on_loss: hold
    edges:
      - {from: DG3, to: DG6, loss: {model: gilbert_elliott, p_gb: 0.05, p_bg: 0.25}}   # bursts

events:
  - {kind: load_step, time: 0.5 s, bus: B1, P: 0.85}
  - {kind: load_ramp, start: 1.5 s, end: 2.5 s, bus: B2, P_from: 0.52, P_to: 0.60}
  # NOT from the paper: the communication and plug-and-play events
  - {kind: link_fail, time: 0.8 s, from: DG1, to: DG2}
  - {kind: dg_leave, time: 1.2 s, dg: DG4}
  - {kind: dg_join, time: 1.8 s, dg: DG4}
  - {kind: link_restore, time: 2.2 s, from: DG1, to: DG2}

outputs:
  figures: [overview, secondary]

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
