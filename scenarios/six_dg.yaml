# yaml-language-server: $schema=../docs/scenario.schema.json
#
# The 6-DG microgrid of Duan et al., section IV-B (Figs 6-9), proposed controller, with DG6
# the synchronous-generator genset the paper has (six_dg_inverter.yaml: an inverter instead).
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
#   * DG6 is the paper's genset (governor, AVR/exciter, PSS), but the paper gives none of its
#     data: the machine is ANDES's GENROU default (x''_q = x''_d), the governor TGOV1, the
#     exciter SEXS and the stabilizer a two-lead-lag PSS, each with its defaults
#     (mgsim/scenario/genset.py names the sources and flags the typical values); rated
#     2.5 kVA (P_max 0.2 pu of 10 kVA is 80 % of it), H = 1 s. Its filter capacitor is its
#     terminal capacitance; the stator replaces the filter inductor.
#   * the paper's 6-DG model is switch-level (PWM); this scenario uses the averaged model.
#   * horizon 3.0 s: the paper's figures are not legible enough to read it; 3.0 s covers the
#     ramp's end at 2.5 s with 0.5 s to settle.
#   * the per-unit base (10 kVA, 380 V), load model (constant_impedance, Q = 0), the
#     communication graph (the line graph), a_ij = 0.7, the open points of eq (14)/(17) and
#     the secondary-control settings other than the period: as in three_dg.yaml.
schema_version: 1
name: six_dg
description: >
  Duan et al. 6-DG microgrid (Table IV lines, Table I filters) with DG6 a synchronous-generator
  genset (governor, exciter, stabilizer), proposed primary control on DG1-DG5, periodic
  secondary control every 0.2 s, a load step at 0.5 s and a load ramp 1.5-2.5 s.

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
  # DG6: the paper's genset; its data are NOT from the paper (see the header).
  - id: DG6
    bus: B6
    P_max: 0.2
    source: synchronous_generator
    filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}   # C: its terminal capacitance (r, L unused)
    machine: {model: sauer_pai_6, S_rated: 2.5 kVA, H: 1.0}
    governor: {model: tgov1}
    exciter: {model: sexs}
    pss: {model: lead_lag}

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

secondary:
  update: {policy: periodic, period: 0.2 s}
  slack: auto

events:
  - {kind: load_step, time: 0.5 s, bus: B1, P: 0.85}
  - {kind: load_ramp, start: 1.5 s, end: 2.5 s, bus: B2, P_from: 0.52, P_to: 0.60}

outputs:
  figures: [overview, secondary, frequency]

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
