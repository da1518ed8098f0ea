//! bumble-sim.
