//! Whether this process may open DDS sockets: only inside a private network namespace whose
//! only interface is loopback, so discovery multicast never leaves the machine.

/// The network interfaces other than loopback (from `/proc/net/dev`).
pub fn non_loopback_interfaces() -> Vec<String> {
    let Ok(text) = std::fs::read_to_string("/proc/net/dev") else {
        return vec!["(cannot read /proc/net/dev)".into()];
    };
    text.lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(|n| n.trim().to_string())
        .filter(|n| !n.is_empty() && n != "lo")
        .collect()
}

/// `Ok` when the only interface is loopback; else the reason DDS tests skip themselves.
pub fn private_namespace() -> Result<(), String> {
    let others = non_loopback_interfaces();
    if others.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "skipped: DDS tests run only in a private network namespace with loopback alone \
             (found {}); run them as `.ci/run` does: unshare -n sh -c 'ip link set lo up; cargo test -p bumble-ros -- --ignored'",
            others.join(", ")
        ))
    }
}
