# The conventional cascaded PI controller with the gains of the paper's Table II.
# Gain units and structure (per unit, dq decoupling, feed-forward 0.95) are mgsim's reading:
# the paper cites its reference [12] for the structure without giving it.
kind: controller_preset
name: pi_table2
description: Cascaded PI, Table II gains (voltage P 0.50 I 10.0; current P 1.00 I 25.0).
controller:
  kind: pi
  voltage: {kp: 0.50, ki: 10.0}
  current: {kp: 1.00, ki: 25.0}
  gain_units: pu
  feedforward: 0.95      # full feed-forward is unstable on the 3-DG plant (docs/controllers.md)
  decoupling: true
