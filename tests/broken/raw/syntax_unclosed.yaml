# bad indentation
schema_version: 1
name: raw
base: {s_base: 10 kVA, v_ll_rms: 380 V
simulation: {horizon: 1 s}
