# Table III's a_ij sweep for two readings of eq (17)'s d i*/dt: the paper's analytic
# derivative (mgsim's default) and the two-sample difference of docs/reproduction.md
# section 7 (NOT from the paper). One line per reading in each metric's figure.
kind: sweep
name: table3_di_ref_dt
description: a_ij 0..1 for di_ref_dt analytic and two_sample_difference (22 points).
scenario: ../../scenarios/three_dg.yaml
aij: "0:1:0.1"
params:
  controller.di_ref_dt: "analytic,two_sample_difference"
