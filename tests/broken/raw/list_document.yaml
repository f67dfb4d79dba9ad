# a list is not a scenario
- schema_version: 1
- name: raw
