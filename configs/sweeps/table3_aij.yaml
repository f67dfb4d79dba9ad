# The paper's Table III experiment: the consensus weight a_ij of the proposed controller swept
# on the 3-DG system of section IV-A. The paper reports a_ij = 0.3, 0.5, 0.7, 0.9, 1.0; this
# sweep takes the full range 0..1 in steps of 0.1 (a_ij = 0 removes the consensus term).
kind: sweep
name: table3_aij
description: Consensus weight a_ij swept 0..1 on the 3-DG system (Table III).
scenario: ../../scenarios/three_dg.yaml
aij: "0:1:0.1"
