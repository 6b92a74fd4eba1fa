//! Arrangements of the macro-filaments of a yarn in its cross-section, touching each other in a
//! hexagonal pattern (centre-to-centre distance 2r).

/// Offsets (u, w) of `n` filaments of radius `r` in a yarn section, centred on (0, 0): complete
/// hexagonal rings for the centred hexagonal numbers 1, 7, 19, 37, …, otherwise staggered rows
/// (rows √3 r apart, every other row shifted by r) of ⌈√n⌉ filaments, the last row partial.
pub fn hexagonal(n: usize, r: f64) -> Vec<(f64, f64)> {
    let mut k = 0;
    while 1 + 3 * k * (k + 1) < n {
        k += 1;
    }
    let mut pts = Vec::with_capacity(n);
    if 1 + 3 * k * (k + 1) == n {
        // Rings: the lattice points of the hexagonal lattice within k steps of the centre.
        let k = k as i64;
        for a in -k..=k {
            for b in (-k).max(-a - k)..=k.min(-a + k) {
                let (fa, fb) = (a as f64, b as f64);
                pts.push((
                    2.0 * r * (fa + 0.5 * fb),
                    2.0 * r * (3f64.sqrt() / 2.0) * fb,
                ));
            }
        }
    } else {
        let per_row = (n as f64).sqrt().ceil() as usize;
        for i in 0..n {
            let (row, col) = (i / per_row, i % per_row);
            let shift = if row % 2 == 1 { r } else { 0.0 };
            pts.push((col as f64 * 2.0 * r + shift, row as f64 * 3f64.sqrt() * r));
        }
    }
    let (cu, cw) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (cu, cw) = (cu / n as f64, cw / n as f64);
    pts.iter().map(|p| (p.0 - cu, p.1 - cw)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filaments_touch_without_overlapping() {
        for n in [1, 7, 19, 25, 37, 12] {
            let p = hexagonal(n, 0.1);
            assert_eq!(p.len(), n);
            let mut min = f64::INFINITY;
            for i in 0..n {
                for j in i + 1..n {
                    min = min.min(((p[i].0 - p[j].0).powi(2) + (p[i].1 - p[j].1).powi(2)).sqrt());
                }
            }
            if n > 1 {
                assert!((min - 0.2).abs() < 1e-12, "n = {n}: closest centres {min}");
            }
        }
    }
}
