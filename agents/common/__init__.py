"""What every tool of the agents uses: output folders with manifests, atomic writes and
interrupts, and episodes of any policy (the SB3-style ``predict`` protocol, rollouts)."""
