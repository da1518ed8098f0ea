//! bumble-agent.
