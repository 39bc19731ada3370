"""The control law: adaptive backstepping with barrier Lyapunov functions and RBF networks,
plus the discrete PID torque loop (`backstepping`)."""
