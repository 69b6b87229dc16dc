"""What every node shares: the one run loop (:mod:`.node_main`), parameters and their descriptors,
publishers and QoS, message conversion and the CDR fast paths, the DDS environment, the CPU plan.
Imports no node."""
