"""What every node shares: its base class (:mod:`.node`), the one run loop (:mod:`.node_main`) and
the spin clock (:mod:`.spin`), parameters and their descriptors, publishers and QoS, message
conversion and the CDR fast paths, the DDS environment and the loopback check of a process's
sockets (:mod:`.sockets`), the CPU plan. Imports no node."""
