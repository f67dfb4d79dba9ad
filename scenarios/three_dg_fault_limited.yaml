# three_dg_fault_limited.yaml: three_dg_fault.yaml with current-limited inverters.
#
# NOT from the paper. The same temporary fault at B2, but every inverter limits its current
# reference to 1.5 pu and its voltage to 1.3 pu (docs/limits.md), so the fault current is
# what limited inverters can feed, not what an unlimited averaged source would. The relays:
#   * overcurrent, definite time 1.2 pu for 0.1 s (below the limit, so they can still see a
#     fault that limited inverters feed) and the ride-through bands of IEEE 1547-2018 Cat. II;
#   * under-voltage load shedding at every bus: 20 % below 0.7 pu for 50 ms;
#   * frequency ride-through of IEEE 1547-2018 (the bus PLLs, docs/frequency.md).
# The relays act; the breaker opens 50 ms after a relay operates.
schema_version: 1
name: three_dg_fault_limited
description: >
  Duan et al. 3-DG meshed microgrid (Table I) with the cascaded PI control (Table II): a
  temporary fault at bus B2 (0.5 + j0.5 ohm) from 0.5 s to 0.62 s with current-limited
  inverters (1.5 pu), acting definite-time overcurrent relays, under-voltage load shedding and
  frequency ride-through (NOT from the paper).

base:
  s_base: 10 kVA          # NOT from the paper
  v_ll_rms: 380 V         # NOT from the paper
  f_nominal: 60 Hz        # Table I: omega_n = 377 rad/s

simulation:
  horizon: 2 s            # NOT from the paper: the fault, the relays, the recovery
  T_s: 100 us
  output_stride: 10       # NOT from the paper: store every 1 ms
  model: averaged

dgs:
  - id: DG1
    bus: B1
    filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}
    P_max: 0.9
    V_set: 1.0
    limits: {current: 1.5, voltage: 1.3}   # NOT from the paper
  - id: DG2
    bus: B2
    filter: {r: 0.51 ohm, L: 4.20 mH, C: 20 uF}
    P_max: 0.8
    V_set: 1.0
    limits: {current: 1.5, voltage: 1.3}   # NOT from the paper
  - id: DG3
    bus: B3
    filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}
    P_max: 1.0
    V_set: 1.0
    limits: {current: 1.5, voltage: 1.3}   # NOT from the paper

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
  figures: [overview, protection, frequency]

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
    - {kind: overcurrent, line: all, curve: definite_time, pickup: 1.2, delay: 100 ms}
    - {kind: voltage_ride_through, dg: all}
    - {kind: frequency_ride_through, dg: all}
    - kind: under_voltage_load_shedding
      bus: all
      stages:
        - {threshold: 0.7, delay: 50 ms, fraction: 0.2}
