//! Free ports for a run's bus, web and onboard screens, picked outside the range the kernel
//! hands out for outgoing connections, so that no agent's connection takes one first.

use anyhow::anyhow;

/// A port p such that p..p+n are all free now, outside the ephemeral range (the launcher's
/// pick, `umr_launch::ports::free_ports`: a port from the ephemeral range may be taken by one
/// of the dozen agents' outgoing connections before the process meant to listen on it starts).
pub fn free_ports(n: usize) -> anyhow::Result<u16> {
    umr_launch::ports::free_ports("127.0.0.1", n, &[]).ok_or_else(|| {
        let (lo, hi) = umr_launch::ports::unassigned_range();
        anyhow!("could not find {n} consecutive free ports on 127.0.0.1 in {lo}..{hi}")
    })
}

pub(super) fn free_port() -> anyhow::Result<u16> {
    free_ports(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;
    use umr_launch::ports::unassigned_range;

    #[test]
    fn ports_are_picked_free_and_outside_the_ephemeral_range() {
        let (lo, hi) = unassigned_range();
        assert!(lo >= 1024 && lo < hi, "{lo}..{hi}");
        let base = free_ports(3).unwrap();
        assert!((lo..=hi).contains(&base), "{base} outside {lo}..{hi}");
        for i in 0..3 {
            TcpListener::bind(("127.0.0.1", base + i)).expect("still free");
        }
        if let Ok(s) = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range") {
            let v: Vec<u16> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert!(
                base + 2 < v[0] || base > v[1],
                "{base} in the ephemeral {v:?}"
            );
        }
    }
}
