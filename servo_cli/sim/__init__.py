"""From a resolved run to a trajectory: the rig's effects, the sampled loop, the batching of
runs."""
