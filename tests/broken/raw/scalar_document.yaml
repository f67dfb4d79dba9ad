# a single value is not a scenario

three_dg
