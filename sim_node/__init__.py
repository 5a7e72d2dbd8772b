"""sim_node: the simulated sandwich beam (reduced FE model) that stands in for the rig."""
