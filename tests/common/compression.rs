//! The loading curve's checks shared by the compression tests (the quick start's cell in
//! tests/compression.rs, the 2 × 2 × 7 cell in tests/interlock_cell_7.rs).

/// The checks every compression run of a cell meets: the planes balance at
/// every step within what the residual and the stabilisation's drag leave (the conditions
/// hold nothing in z: Σ_z of the filaments' forces is the residual's and the drag's,
/// |Σ r_z| ≤ √n ‖r‖), the penetrations stay below `pen` × r_M, and (`monotone`) the thickness
/// falls and the fibre volume fraction rises at every step.
pub fn check_curve(
    r: &tela::core::run::RunResult,
    curve: &[tela::plugins::load::transverse_compression::CurveRow],
    pen: f64,
    monotone: bool,
) {
    assert_eq!(curve.len(), r.records.len());
    let n = (r.model.n_dofs() as f64).sqrt();
    for (i, (row, rec)) in curve.iter().zip(&r.records).enumerate() {
        println!(
            "compaction {:.4}: pressure {:.4e}, top {:.4e}, bottom {:.4e}, Vf {:.4}, penetration {:.4} r, drag {:.2e}",
            row.compaction, row.pressure, row.top_force, row.bottom_force,
            row.fibre_volume_fraction, row.max_penetration, row.drag
        );
        assert!((row.drag - rec.drag).abs() <= 1e-9 * rec.drag.max(1e-300));
        let imbalance = (row.top_force + row.bottom_force).abs();
        assert!(
            imbalance <= n * (rec.residual + rec.drag) + 1e-12,
            "step {}: planes {} and {} out of balance (residual {}, drag {})",
            row.step,
            row.top_force,
            row.bottom_force,
            rec.residual,
            rec.drag
        );
        assert!(
            row.max_penetration < pen,
            "step {}: {} r",
            row.step,
            row.max_penetration
        );
        if monotone && i > 0 && row.lambda > curve[i - 1].lambda {
            assert!(row.thickness < curve[i - 1].thickness, "step {}", row.step);
            assert!(
                row.fibre_volume_fraction > curve[i - 1].fibre_volume_fraction,
                "step {}",
                row.step
            );
        }
    }
}

/// The end of a compression to half the thickness: the planes at half the initial gap, the
/// stage at rest (drag below 10⁻³ of the reactions) and the planes balanced to `balance` of
/// the top plane's force.
pub fn check_half_thickness_at_rest(
    r: &tela::core::run::RunResult,
    curve: &[tela::plugins::load::transverse_compression::CurveRow],
    balance: f64,
) {
    let last = curve.last().unwrap();
    assert!((last.compaction - 0.5).abs() < 1e-12, "{}", last.compaction);
    let drag = r.summary.final_drag_ratio.unwrap_or(0.0);
    assert!(drag < 1e-3, "not at rest: drag {drag} of the reactions");
    assert!(
        (last.top_force + last.bottom_force).abs() < balance * last.top_force,
        "planes {} and {}",
        last.top_force,
        last.bottom_force
    );
}
