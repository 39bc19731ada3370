"""The independent Radau solution of the open loop (scipy), which the tests and `fj-perf` compare against."""
