schema_version: 1
name: one
---
schema_version: 1
name: two
