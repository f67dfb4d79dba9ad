"""Pure physics functions: arrays in, arrays out. Never imports pydantic, h5py or matplotlib."""
