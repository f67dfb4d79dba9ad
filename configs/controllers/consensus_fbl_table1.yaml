# The proposed consensus + feedback-linearization controller with the gains of Table I.
# a_ij = 0.7 is the weight the paper's text singles out; the open points of eqs (14)/(17)
# take mgsim's defaults (see docs/scenario.md).
kind: controller_preset
name: consensus_fbl_table1
description: Proposed controller, Table I gains (K_v = 250, K_i = 25), a_ij = 0.7.
controller:
  kind: consensus_fbl
  K_v: 250
  K_i: 25
  a_ij: 0.7
