# the next line holds a Latin-1 byte
schema_version: 1
name: café
