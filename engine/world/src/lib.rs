//! bumble-world.
