"""The command-line tools `fj-demo`, `fj-perf` and `fj-sim`, and the argument handling
they share (`fj-bench` is `fj_gym.bench`)."""
