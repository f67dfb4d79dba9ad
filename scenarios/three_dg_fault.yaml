# yaml-language-server: $schema=../docs/scenario.schema.json
#
# A temporary bus fault on the 3-DG microgrid of Duan et al. (three_dg_pi.yaml's plant and
# PI control), with acting overcurrent relays and an auto-recloser: the fault, the relay
# operations, the breakers opening (islanding B2, then every bus), the fault clearing and
# the reclosing, in one run. None of
# the event or protection data is from the paper (the paper has no faults); see
# docs/protection.md and docs/events.md. The PI baseline is used because the proposed
# controller's analytic d i*/dt is unstable once a line is out (docs/events.md).
#
# Where every value comes from:
#   filters r_f, L_f, C_f ........ Table I (r_f1..3, L_f1..3, C_f1..3)
#   lines r_l, L_l ............... Table I (r_l12, r_l23, r_l31; mesh 1-2, 2-3, 3-1 as Fig 1)
#   PI gains ..................... Table II (voltage P 0.50, I 10.0; current P 1.00, I 25.0)
#   omega_n = 377 rad/s .......... Table I (f_nominal = 60 Hz)
#   T_s = 1e-4 s ................. Table I
#   P_max 0.9 / 0.8 / 1.0 pu ..... section IV-A text
#   loads 0.51 / 0.51 / 0.60 pu .. section IV-A text; load 1 steps to 0.61 pu at 0.5 s
#   V_set 1.0 pu ................. section IV-A text ("RMS voltage settings of 1.0, 1.0, 1.0 pu")
#   horizon 2.5 s ................ section IV-A text ("2.5-second simulation")
#   secondary once at the step ... section IV-A text ("only activated once at the instant of
#                                  time of load change")
#
# NOT from the paper (flagged):
#   * the per-unit base (10 kVA, 380 V line-to-line): the paper never states its base;
#     chosen so that the Table I filter carries about 1 pu of current with a small drop.
#   * load model constant_impedance, Q = 0: the paper says "constant load" and "active power
#     loads" only.
#   * the communication graph: the paper does not draw it; the default (the line graph, here
#     the full triangle) is used.
#   * the PI structure: the paper cites [12] without giving it. Gains are read as per unit of
#     the base above, with dq decoupling and a feed-forward factor of 0.95: full feed-forward
#     makes this loop unstable (see docs/controllers.md).
#   * secondary-control settings (consensus weights rule, tolerance, DC line model, slack
#     rule "auto" = largest P_max, which is DG3 here as the paper says).
#   * output stride and figure list.
schema_version: 1
name: three_dg_fault
description: >
  Duan et al. 3-DG meshed microgrid (Table I) with the cascaded PI control (Table II): a
  temporary fault at bus B2 (0.5 + j0.5 ohm) from 0.5 s to 0.62 s, acting overcurrent relays
  (very inverse, instantaneous element), a 50 ms breaker and a 0.3 s auto-reclose.

base:
  s_base: 10 kVA          # NOT from the paper
  v_ll_rms: 380 V         # NOT from the paper
  f_nominal: 60 Hz        # Table I: omega_n = 377 rad/s

simulation:
  horizon: 5 s            # NOT from the paper: the fault and the reclose, then the recovery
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
  kind: pi
  voltage: {kp: 0.50, ki: 10.0}
  current: {kp: 1.00, ki: 25.0}
  gain_units: pu          # NOT from the paper
  feedforward: 0.95       # NOT from the paper: full feed-forward (1.0) is unstable on this
                          # plant (a +0.99/s mode, docs/controllers.md); 0.95 is stable
  decoupling: true        # NOT from the paper

secondary:
  update: {policy: on_events}
  slack: auto

events:  # NOT from the paper: a temporary fault (the arc extinguishes at 0.62 s)
  - {kind: bus_fault, time: 0.5 s, clear: 0.62 s, bus: B2, R: 0.5 ohm, X: 0.5 ohm}

outputs:
  figures: [overview, protection]

# NOT from the paper: common-practice settings for a fault study (docs/protection.md):
# phase overcurrent on every line, IEC very inverse, pickup 1.25 pu of I_base, TMS 0.05,
# instantaneous element at 4 pu (above the load-step surges, below the fault currents); the
# relays act: a 50 ms breaker (3 cycles at 60 Hz) and a one-shot auto-reclose 0.3 s after
# the breaker opens. Voltage ride-through at the IEEE Std 1547-2018 Category II defaults
# (they report: DG trips are not modelled).
protection:
  act: true
  breaker_time: 50 ms
  reclose_after: 300 ms
  relays:
    - {kind: overcurrent, line: all, curve: very_inverse, pickup: 1.25, time_multiplier: 0.05, instantaneous: 4.0}
    - {kind: voltage_ride_through, dg: all}
