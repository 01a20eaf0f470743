"""Plant models of the DS testbed (dissertation chapter 3): the AMD, the AMD on the physical
subsystem, the locked and imitated systems, and their sample-by-sample simulation blocks."""
