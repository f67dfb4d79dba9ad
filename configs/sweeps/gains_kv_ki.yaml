# A grid over the proposed controller's two gains around Table I (K_v = 250, K_i = 25), for
# the 3-DG system. Not an experiment of the paper: a sensitivity study.
kind: sweep
name: gains_kv_ki
description: K_v and K_i around their Table I values, cartesian product (9 points).
scenario: ../../scenarios/three_dg.yaml
params:
  controller.K_v: "125,250,500"
  controller.K_i: "12.5,25,50"
