//! The process's peak resident memory, for the stage tables `dipolar fit` and `dipolar
//! simulate` print and `report.json` keeps (Linux: `VmHWM` of `/proc/self/status`;
//! elsewhere unknown).

/// Peak resident set size of this process so far, bytes (`None` where the system does
/// not say).
pub fn peak_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_vm_hwm(&status)
}

/// `VmHWM:   1234 kB` of a `/proc/<pid>/status` text, in bytes.
fn parse_vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let mut words = line["VmHWM:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    match words.next()? {
        "kB" => value.checked_mul(1024),
        _ => None,
    }
}

/// `bytes` for people: MiB under a GiB, else GiB, two decimals.
pub fn human(bytes: u64) -> String {
    const MIB: f64 = 1024.0 * 1024.0;
    let b = bytes as f64;
    if b < 1024.0 * MIB { format!("{:.0} MiB", b / MIB) } else { format!("{:.2} GiB", b / (1024.0 * MIB)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_high_water_mark_is_read_in_bytes_and_odd_lines_are_none() {
        let status = "Name:\tdipolar\nVmPeak:\t 900 kB\nVmHWM:\t  1536 kB\nVmRSS:\t 1000 kB\n";
        assert_eq!(parse_vm_hwm(status), Some(1536 * 1024));
        assert_eq!(parse_vm_hwm("VmHWM: lots kB"), None);
        assert_eq!(parse_vm_hwm("VmHWM: 12 MB"), None);
        assert_eq!(parse_vm_hwm("Name: x"), None);
        if cfg!(target_os = "linux") {
            assert!(peak_bytes().is_some_and(|b| b > 1 << 20), "this test's own process holds over a MiB");
        }
        assert_eq!(human(3 << 29), "1.50 GiB");
        assert_eq!(human(300 << 20), "300 MiB");
    }
}
