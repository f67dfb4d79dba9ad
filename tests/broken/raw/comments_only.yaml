# a scenario file with nothing but comments

# still nothing
