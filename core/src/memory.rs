//! Resident memory: the process's peak, and with `TELA_MEMORY` set, where it peaks.
//!
//! Linux keeps the peak resident set size (VmHWM in /proc/self/status) and resets it when "5"
//! is written to /proc/self/clear_refs. [`mark`] prints the peak since the last mark and the
//! resident size now, then resets the peak, so that each phase of a Newton iteration —
//! detection, assembly, preconditioner, Krylov, outputs — shows its own high-water mark; the
//! largest of those marks is kept so that [`peak_mb`] still reports the run's peak. Elsewhere
//! (no /proc) nothing is printed and the peak is unknown.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

/// The largest peak reset by a mark so far [kB].
static RESET_PEAK_KB: AtomicU64 = AtomicU64::new(0);

/// Whether `TELA_MEMORY` is set (read once).
pub fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("TELA_MEMORY").is_some())
}

/// (VmHWM, VmRSS) of this process [kB].
fn status_kb() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    Some((field("VmHWM:")?, field("VmRSS:")?))
}

/// The process's peak resident set size so far [MB] (absent without /proc).
pub fn peak_mb() -> Option<f64> {
    let (hwm, _) = status_kb()?;
    Some(hwm.max(RESET_PEAK_KB.load(Ordering::Relaxed)) as f64 / 1024.0)
}

/// With `TELA_MEMORY` set: prints on standard error the peak resident size since the last
/// mark and the resident size now, labelled `phase`, and starts a new peak.
pub fn mark(phase: &str) {
    if !enabled() {
        return;
    }
    let Some((hwm, rss, reset)) = reset_peak() else {
        return;
    };
    eprintln!(
        "      memory {phase:<14} peak {:8.1} MB  now {:8.1} MB{}",
        hwm as f64 / 1024.0,
        rss as f64 / 1024.0,
        if reset { "" } else { "  (peak not reset)" }
    );
}

/// Keeps the peak so far in [`RESET_PEAK_KB`] and starts a new one: (VmHWM, VmRSS) before
/// the reset [kB], and whether the kernel took it (absent without /proc).
fn reset_peak() -> Option<(u64, u64, bool)> {
    let (hwm, rss) = status_kb()?;
    RESET_PEAK_KB.fetch_max(hwm, Ordering::Relaxed);
    let reset = std::fs::write("/proc/self/clear_refs", "5").is_ok();
    Some((hwm, rss, reset))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The peak survives the marks' resets (`reset_peak`, what `mark` does): after a reset the
    /// process's own VmHWM falls to its resident size, the reported peak stays at what it was
    /// with the allocation. The kernel syncs each thread's resident-page counts lazily (and the
    /// test harness runs tests in parallel threads), so the sizes read agree to a few MB, not to
    /// the page: 64 MB allocated, checked to within 8 MB.
    #[test]
    fn the_peak_is_kept_across_resets() {
        if peak_mb().is_none() {
            return; // no /proc here
        }
        let big = vec![1u8; 64 << 20];
        std::hint::black_box(&big);
        let (_, with) = status_kb().unwrap();
        drop(big);
        reset_peak().unwrap();
        let slack_mb = 8.0;
        assert!(
            peak_mb().unwrap() >= with as f64 / 1024.0 - slack_mb,
            "peak {} MB, resident with the allocation {} MB",
            peak_mb().unwrap(),
            with as f64 / 1024.0
        );
    }
}
