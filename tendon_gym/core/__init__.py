"""The compiled simulator: the declarations (parameters, layout, geometry), the corrected
dynamics, sensors, tasks, reward, random numbers and the fused kernel over a batch of envs.
It imports nothing of the package above it (the Gymnasium face, sysid, agents)."""
