//! The Krylov path's split of the tangent (docs/solver.md): the within-particle blocks of every
//! contact element assembled filament by filament on the beams' pattern, plus the couplings
//! between filaments applied by the engine's operator, give the same product as the whole
//! contact tangent assembled into a pattern that holds every coupling — on a small fabric of
//! parallel and crossing macro-filaments in contact, deformed (flattened, sheared sections), with
//! and without friction, with some DOFs prescribed.

use tela::core::bc::{LoadState, TangentSink};
use tela::core::contact::ContactEngine;
use tela::core::linear::Operator;
use tela::core::solver::assembly::{DofMap, System};

fn scenario(friction: f64) -> tela::core::scenario::Scenario {
    tela::init();
    let text = format!(
        r#"Scenario(
    title: "split",
    topology: Explicit(filaments: [
        (name: "x0", from: (-1, -0.17, 0), to: (1, -0.17, 0), elements: 8, radius: 0.1),
        (name: "x1", from: (-1, 0, 0.01), to: (1, 0, 0.01), elements: 8, radius: 0.1),
        (name: "x2", from: (-1, 0.17, 0), to: (1, 0.17, 0), elements: 8, radius: 0.1),
        (name: "y0", from: (-0.3, -1, 0.15), to: (-0.3, 1, 0.17), elements: 8, radius: 0.1),
        (name: "y1", from: (0.4, -1, 0.16), to: (0.4, 1, 0.14), elements: 8, radius: 0.1),
    ]),
    material: StVenantKirchhoff(young: 276000.0, poisson: 0.3),
    beam: EnhancedDirectorBeam(),
    contact: (law: PenaltyCoulomb(penalty: Auto, regularisation: 0.05, friction: {friction}, slip_length: 0.01), spacing: 0.5),
    load: Ramp(increments: 10),
)"#
    );
    tela::core::scenario::parse(&text, std::path::Path::new("split.ron")).unwrap()
}

/// A sink into a dense matrix over the free DOFs.
struct Dense<'a> {
    n: usize,
    dofs: &'a DofMap,
    k: Vec<f64>,
}
impl TangentSink for Dense<'_> {
    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (fi, fj) = (self.dofs.free_of[i], self.dofs.free_of[j]);
        if fi != usize::MAX && fj != usize::MAX {
            self.k[fj * self.n + fi] += v;
        }
    }
}

fn check(friction: f64) {
    let s = scenario(friction);
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let stages = vec!["load".to_string()];
    let mut engine = ContactEngine::new(settings, 276000.0, &model, &stages).unwrap();
    // A deformed state: sections flattened and sheared, centroids moved, friction slipping.
    let p = model.layout.per_node;
    let mut q = model.reference.clone();
    for (i, v) in q.iter_mut().enumerate() {
        *v += 0.004 * ((i * 37 % 11) as f64 - 5.0) / 5.0 * if i % p < 3 { 1.0 } else { 2.0 };
    }
    let ls = |lambda| LoadState {
        stage: 0,
        stage_name: "load",
        lambda,
    };
    engine.detect(&model, &model.reference, &ls(0.0), &ls(0.1), &stages);
    let crossing = engine
        .elements
        .iter()
        .filter(
            |e| matches!(e.pair, tela::core::contact::element::Pair::Filaments { a, b, .. } if a != b),
        )
        .count();
    assert!(crossing > 20, "only {crossing} elements between filaments");
    // The first filament's first node fixed.
    let fixed: Vec<usize> = (0..p).collect();
    let dofs = DofMap::new(model.n_dofs(), &fixed);
    let n = dofs.n_free();
    let x: Vec<f64> = (0..n).map(|i| ((i * 29 % 13) as f64 - 6.0) / 6.0).collect();

    // The whole contact tangent, assembled.
    let mut r_full = vec![0.0; model.n_dofs()];
    let mut full = Dense {
        n,
        dofs: &dofs,
        k: vec![0.0; n * n],
    };
    engine.assemble(&q, &mut r_full, Some(&mut full));
    let expected: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| full.k[j * n + i] * x[j]).sum())
        .collect();
    let active = engine
        .elements
        .iter()
        .filter(|e| e.normal_force > 0.0)
        .count();
    assert!(active > 10, "{active} active elements");
    if friction > 0.0 {
        assert!(
            engine
                .elements
                .iter()
                .any(|e| e.linearisation.friction.is_some()),
            "friction in play"
        );
    }

    // The split: within-particle blocks on the beams' pattern, the rest by the operator.
    let mut system = System::new(&model, dofs.clone(), &[]);
    let mut r_split = vec![0.0; model.n_dofs()];
    system.add_contact_within(&model, &mut engine, &q, &mut r_split, true);
    // Assembled again (the next Newton iteration), the same values: the per-thread sums by beam
    // element keep nothing from one assembly to the next, prescribed rows and columns included.
    let first = system.k.values.clone();
    system.k.values.iter_mut().for_each(|v| *v = 0.0);
    system.add_contact_within(
        &model,
        &mut engine,
        &q,
        &mut vec![0.0; model.n_dofs()],
        true,
    );
    assert!(first == system.k.values, "a second assembly differs");
    let free = dofs.filament_ranges(&model);
    let global: Vec<_> = (0..model.filaments.len())
        .map(|f| model.dof_range(f))
        .collect();
    let op = engine.cross_coupling(&dofs.free_of, &dofs.free, &free, &global);
    let mut y = vec![0.0; n];
    system.k.mul_vec(&x, &mut y);
    let mut cross = vec![0.0; n];
    op.apply(&x, &mut cross);
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst = 0.0f64;
    for i in 0..n {
        worst = worst.max((y[i] + cross[i] - expected[i]).abs());
    }
    assert!(
        worst <= 1e-12 * scale,
        "product differs by {worst:e} (of {scale:e})"
    );
    let cross_size = cross.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        cross_size > 1e-3 * scale,
        "the operator carries the couplings: {cross_size:e}"
    );
    // The residuals agree too (filament by filament against element by element).
    let rscale = r_full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let rworst = r_full
        .iter()
        .zip(&r_split)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        rworst <= 1e-13 * rscale,
        "residual differs by {rworst:e} (of {rscale:e})"
    );
}

#[test]
fn split_tangent_is_the_whole_contact_tangent_without_friction() {
    check(0.0);
}

#[test]
fn split_tangent_is_the_whole_contact_tangent_with_friction() {
    check(0.3);
}
