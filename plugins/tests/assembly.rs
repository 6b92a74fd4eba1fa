//! The assembled global tangent equals the finite-difference derivative of the assembled
//! residual (checks the scatter of element matrices into the sparse pattern, with some DOFs
//! prescribed), and assembly is bit-identical for 1 and 2 threads.

use tela_core::prelude::*;
use tela_core::solver::assembly::{DofMap, System};

fn model() -> Model {
    tela_plugins::link();
    let text = r#"Scenario(title: "t",
        topology: Explicit(filaments: [
            (name: "a", from: (0, 0, 0), to: (1, 0.2, 0), elements: 3, radius: 0.05),
            (name: "b", from: (0, 1, 0), to: (0.3, 1, 1), elements: 2, radius: 0.04, bundle: 7),
        ]),
        material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(),
        load: Ramp())"#;
    tela_core::scenario::parse(text, std::path::Path::new("t"))
        .unwrap()
        .build()
        .unwrap()
}

fn perturbed(m: &Model) -> Vec<f64> {
    m.reference
        .iter()
        .enumerate()
        .map(|(i, v)| v + 0.02 * (((i * 37) % 17) as f64 / 8.0 - 1.0))
        .collect()
}

#[test]
fn assembled_tangent_is_the_derivative_of_the_assembled_residual() {
    let m = model();
    let fixed: Vec<usize> = (0..9).chain([40, 41, 60]).collect();
    let mut sys = System::new(&m, DofMap::new(m.n_dofs(), &fixed), &[]);
    let q = perturbed(&m);
    let n = m.n_dofs();
    let mut r = vec![0.0; n];
    sys.assemble(&m, &q, &mut r, true);
    let k = sys.k.clone();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for (fj, &gj) in sys.dofs.free.clone().iter().enumerate() {
        let mut qp = q.clone();
        qp[gj] += h;
        let mut rp = vec![0.0; n];
        sys.assemble(&m, &qp, &mut rp, false);
        qp[gj] -= 2.0 * h;
        let mut rm = vec![0.0; n];
        sys.assemble(&m, &qp, &mut rm, false);
        for (fi, &gi) in sys.dofs.free.iter().enumerate() {
            let fd = (rp[gi] - rm[gi]) / (2.0 * h);
            let kv = k.slot(fi, fj).map(|s| k.values[s]).unwrap_or(0.0);
            worst = worst.max((fd - kv).abs());
            scale = scale.max(kv.abs());
        }
    }
    assert!(
        worst < 1e-6 * scale,
        "max |K - FD| = {worst:e}, |K| = {scale:e}"
    );
}

#[test]
fn assembly_is_identical_for_one_and_two_threads() {
    let m = model();
    let q = perturbed(&m);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sys = System::new(&m, DofMap::new(m.n_dofs(), &[0, 1, 2]), &[]);
            let mut r = vec![0.0; m.n_dofs()];
            let e = sys.assemble(&m, &q, &mut r, true);
            (
                e.to_bits(),
                r.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                sys.k.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            )
        })
    };
    assert_eq!(run(1), run(2));
}
