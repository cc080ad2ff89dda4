"""Controllers with an SB3-style ``predict``: the paper's controller in its own and in
tracking form, the LQR with a Kalman filter, and the privileged sampling MPC (the bound)."""
