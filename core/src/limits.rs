//! Size limits: what a model will need, estimated from the topology's parameters before any of
//! it is allocated, and the bounds on what Tela reads.
//!
//! The estimate is a lower bound, so that only what surely cannot fit is refused:
//!
//! * each DOF costs at least [`BYTES_PER_DOF`]: its share of the tangent (a beam node couples
//!   with its neighbours, about 27 stored entries per row, value and index) and of the factor
//!   or preconditioner, plus the dozen solver vectors;
//! * each contact point (one per `spacing` × r of centreline) costs at least
//!   [`BYTES_PER_CONTACT_POINT`]: one contact element with its detection data (measured at
//!   about 1.6 kB per element; a superimposed start has several elements per point).
//!
//! A model whose estimate exceeds the machine's memory (`MemTotal` of `/proc/meminfo`) is
//! refused with the estimate in the message; `tela check` prints the estimate of every
//! scenario.

use crate::error::{Error, Result};

/// Least memory a DOF needs [bytes].
pub const BYTES_PER_DOF: f64 = 1000.0;
/// Least memory a contact point needs [bytes].
pub const BYTES_PER_CONTACT_POINT: f64 = 1600.0;
/// Largest scenario file read [bytes] (a scenario is a few kB; the bound stops `/dev/zero`).
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;
/// Largest checkpoint read [bytes].
pub const MAX_CHECKPOINT_BYTES: u64 = 64 << 30;

/// What a topology will generate, from its parameters alone (floating point, so that absurd
/// counts do not overflow).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TopologySize {
    pub filaments: f64,
    pub nodes: f64,
    /// Total length of the centrelines [length].
    pub length: f64,
    /// Smallest filament radius [length].
    pub min_radius: f64,
}

/// The estimate of a model's size.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    pub filaments: f64,
    pub nodes: f64,
    pub dofs: f64,
    /// Contact points along the centrelines (0 without contact between filaments or tools).
    pub contact_points: f64,
    /// Least memory [bytes].
    pub bytes: f64,
}

impl Estimate {
    /// From a topology's size, the DOFs per node and the contact spacing (× r), if contact is on.
    pub fn new(size: &TopologySize, per_node: usize, contact_spacing: Option<f64>) -> Self {
        let dofs = size.nodes * per_node as f64;
        let contact_points = match contact_spacing {
            Some(s) if size.min_radius > 0.0 => size.length / (s * size.min_radius),
            _ => 0.0,
        };
        Self {
            filaments: size.filaments,
            nodes: size.nodes,
            dofs,
            contact_points,
            bytes: dofs * BYTES_PER_DOF + contact_points * BYTES_PER_CONTACT_POINT,
        }
    }

    /// One line: "1 980 DOFs, 220 nodes, 3 400 contact points: at least 8.1 MB".
    pub fn describe(&self) -> String {
        let mut s = format!(
            "{} filaments, {} nodes, {} DOFs",
            count(self.filaments),
            count(self.nodes),
            count(self.dofs)
        );
        if self.contact_points > 0.0 {
            s.push_str(&format!(", {} contact points", count(self.contact_points)));
        }
        s.push_str(&format!(": at least {}", bytes(self.bytes)));
        s
    }

    /// Refuses a model that cannot fit in `memory` bytes (the machine's, by default).
    pub fn admit(&self, memory: Option<f64>) -> Result<()> {
        let finite = [self.nodes, self.dofs, self.contact_points, self.bytes]
            .iter()
            .all(|v| v.is_finite());
        match memory {
            Some(m) if !finite || self.bytes > m => Err(Error::model(format!(
                "the model is too large for this machine: {} of memory needed ({}), {} installed; reduce the number of filaments or elements, or the contact spacing's resolution",
                bytes(self.bytes),
                self.describe(),
                bytes(m)
            ))),
            _ if !finite => Err(Error::model(format!(
                "the model's size is not finite ({})",
                self.describe()
            ))),
            _ => Ok(()),
        }
    }
}

/// The machine's memory [bytes]: `MemTotal` of `/proc/meminfo` (none elsewhere).
pub fn machine_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

fn count(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v < 1e6 {
        let n = v.round() as u64;
        let s = n.to_string();
        let mut out = String::new();
        for (i, c) in s.chars().enumerate() {
            if i > 0 && (s.len() - i) % 3 == 0 {
                out.push(' ');
            }
            out.push(c);
        }
        out
    } else {
        format!("{v:.3e}")
    }
}

fn bytes(b: f64) -> String {
    if !b.is_finite() {
        return format!("{b} B");
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = b;
    let mut i = 0;
    while v >= 1000.0 && i + 1 < units.len() {
        v /= 1000.0;
        i += 1;
    }
    if i + 1 == units.len() && v >= 1000.0 {
        return format!("{b:.3e} B");
    }
    format!("{v:.1} {}", units[i])
}

/// Reads a text file of at most `limit` bytes (a device or a file beyond it is refused, not
/// read to its end).
pub fn read_bounded(path: &std::path::Path, limit: u64, what: &str) -> Result<String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut buf = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, e))?;
    if buf.len() as u64 > limit {
        return Err(Error::Other(format!(
            "{}: larger than {} — not a {what}",
            path.display(),
            bytes(limit as f64)
        )));
    }
    String::from_utf8(buf).map_err(|e| {
        Error::Other(format!(
            "{}: not UTF-8 text (invalid byte at offset {}) — not a {what}",
            path.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimate_refuses_what_cannot_fit() {
        let s = TopologySize {
            filaments: 1.0,
            nodes: 1e9,
            length: 1e9,
            min_radius: 1.0,
        };
        let e = Estimate::new(&s, 9, None);
        assert_eq!(e.dofs, 9e9);
        let err = e.admit(Some(8e9)).unwrap_err().to_string();
        assert!(err.contains("9.0 TB") && err.contains("8.0 GB"), "{err}");
        assert!(Estimate::new(&s, 9, None).admit(None).is_ok());
        let small = TopologySize { nodes: 41.0, ..s };
        assert!(Estimate::new(&small, 9, None).admit(Some(8e9)).is_ok());
        assert_eq!(count(1980.0), "1 980");
    }
}
