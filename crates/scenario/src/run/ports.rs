//! Free ports for a run's bus, web and onboard screens, picked outside the range the kernel
//! hands out for outgoing connections, so that no agent's connection takes one first.

use std::net::TcpListener;

use anyhow::bail;

/// Ports the kernel does not hand out for outgoing connections. A port picked from the
/// ephemeral range (what binding port 0 gives) is free when picked but may be taken by one of
/// the dozen agents' outgoing connections before the process meant to listen on it starts.
fn unassigned_range() -> (u16, u16) {
    let ephemeral = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| {
            let mut it = s.split_whitespace().map(|v| v.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((32768, 60999));
    if ephemeral.0 > 12000 {
        (10000, ephemeral.0 - 1)
    } else {
        (ephemeral.1.saturating_add(1).max(1024), 65535)
    }
}

/// A port p such that p..p+n are all free now, outside the ephemeral range.
pub fn free_ports(n: usize) -> anyhow::Result<u16> {
    let (lo, hi) = unassigned_range();
    let span = (hi as u64).saturating_sub(lo as u64 + n as u64).max(1);
    // Spread runs side by side over the range: the process id and the clock pick the start.
    let seed = std::process::id() as u64 * 7919
        + std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos() as u64)
            .unwrap_or(0);
    for k in 0..200u64 {
        let base = lo as u64 + (seed + k * 104_729) % span;
        let base = base as u16;
        let ok = (0..n).all(|i| TcpListener::bind(("127.0.0.1", base + i as u16)).is_ok());
        if ok {
            return Ok(base);
        }
    }
    bail!("could not find {n} consecutive free ports on 127.0.0.1 in {lo}..{hi}")
}

pub(super) fn free_port() -> anyhow::Result<u16> {
    free_ports(1)
}

#[cfg(test)]
mod tests {
    use super::*;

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
