//! What a run would refuse before its first increment, checked without solving: the
//! prescribed DOFs of the conditions (no DOF prescribed twice), every rigid body held, the
//! start state finite, and — for `tela check` — a structure supported (the tangent at the
//! start factorises). Conditions are named by their place in the scenario, `conditions[i]
//! (Plugin 'label')`, numbered from 0 as everywhere else.

use super::assembly::{DofMap, System};
use crate::bc::{BcContext, BoundaryCondition, LoadState};
use crate::error::{Error, Result};
use crate::model::Model;

/// `conditions[i] (Plugin 'label')`.
pub fn condition_name(i: usize, c: &dyn BoundaryCondition) -> String {
    match c.label() {
        Some(l) => format!("conditions[{i}] ({} '{l}')", c.plugin_name()),
        None => format!("conditions[{i}] ({})", c.plugin_name()),
    }
}

/// The DOFs the conditions prescribe at the start, refusing a DOF prescribed by two of them.
pub fn prescribed_dofs(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    bcx: &BcContext,
    ls0: &LoadState,
) -> Result<Vec<usize>> {
    let mut owner = vec![usize::MAX; model.n_dofs()];
    let mut all = Vec::new();
    for (ci, c) in conditions.iter().enumerate() {
        let mut out = Vec::new();
        c.prescribed(bcx, ls0, &mut out);
        for &(d, _) in &out {
            if d >= owner.len() {
                return Err(Error::model(format!(
                    "{} prescribes DOF {d}, beyond the model's {} DOFs",
                    condition_name(ci, &**c),
                    owner.len()
                )));
            }
            if owner[d] != usize::MAX && owner[d] != ci {
                let o = owner[d];
                return Err(Error::model(format!(
                    "{} and {} both prescribe DOF {d} ({}); a DOF can be prescribed by one condition only",
                    condition_name(o, &*conditions[o]),
                    condition_name(ci, &**c),
                    model.describe_dof(d)
                )));
            }
            owner[d] = ci;
            all.push(d);
        }
    }
    // The stored orientations of a layout with rotational DOFs are never unknowns; a condition
    // may prescribe them (a clamp, a rotation), otherwise the beam model updates them.
    for d in model.state_dofs() {
        if owner[d] == usize::MAX {
            all.push(d);
        }
    }
    Ok(all)
}

/// The residual, the loads and the tangent at the start of the run are finite: a non-finite
/// value there (a modulus of 10³⁰⁸, a load of 10³⁰⁰) is no matter of increment size; the run
/// stops at once and names the first DOF concerned.
pub fn finite_start(
    model: &Model,
    q: &[f64],
    r_int: &[f64],
    f_ext: &[f64],
    tangent: &[f64],
) -> std::result::Result<(), String> {
    let first_bad = |v: &[f64]| v.iter().position(|x| !x.is_finite());
    if let Some(d) = first_bad(q) {
        return Err(format!(
            "the start state is not finite at DOF {d} ({}): {}",
            model.describe_dof(d),
            q[d]
        ));
    }
    if let Some(d) = first_bad(f_ext) {
        return Err(format!(
            "the external load is not finite at DOF {d} ({}): {}; check the conditions' loads",
            model.describe_dof(d),
            f_ext[d]
        ));
    }
    if let Some(d) = first_bad(r_int) {
        return Err(format!(
            "non-finite residual at the first iteration of the run, at DOF {d} ({}): {} — the stiffness overflows (check the material's modulus and the sections); no smaller increment can cure it",
            model.describe_dof(d),
            r_int[d]
        ));
    }
    if let Some(i) = first_bad(tangent) {
        return Err(format!(
            "non-finite tangent at the first iteration of the run (stored entry {i}: {}) — the stiffness overflows (check the material's modulus and the sections); no smaller increment can cure it",
            tangent[i]
        ));
    }
    Ok(())
}

/// The prescribed DOFs (none prescribed twice) and every rigid body held by some condition,
/// as the solver checks them before its first increment: what `tela run` refuses before it
/// touches the output directory. Returns the start's system and state.
pub fn held(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    stage_names: &[String],
) -> Result<(System, Vec<f64>)> {
    let bcx = BcContext {
        model,
        stages: stage_names,
    };
    let ls0 = LoadState {
        stage: 0,
        stage_name: &stage_names[0],
        lambda: 0.0,
    };
    let prescribed = prescribed_dofs(model, conditions, &bcx, &ls0)?;
    let dofmap = DofMap::new(model.n_dofs(), &prescribed);
    let extra: Vec<[usize; 2]> = conditions.iter().flat_map(|c| c.couplings(&bcx)).collect();
    let mut system = System::new(model, dofmap, &extra);
    let mut q0 = model.reference.clone();
    {
        let mut out = Vec::new();
        for c in conditions {
            c.prescribed(&bcx, &ls0, &mut out);
        }
        for (d, v) in out {
            q0[d] = v;
        }
    }
    super::increment::check_bodies(model, conditions, &bcx, &ls0, &q0, &mut system)?;
    Ok((system, q0))
}

/// Largest number of free DOFs for which `tela check` factorises the start tangent.
pub const CHECK_FACTOR_LIMIT: usize = 200_000;

/// What the solver checks before its first increment, for `tela check`: the prescribed DOFs,
/// every rigid body held, and — without contact or stabilisation, which can hold what the
/// conditions leave free, and up to [`CHECK_FACTOR_LIMIT`] free DOFs — a tangent at the start
/// that factorises (a structure left without support has a singular one). Returns a note on
/// what was not checked, if anything.
pub fn preflight(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    stage_names: &[String],
    settings: &super::Newton,
    contact: bool,
    stabilised: bool,
) -> Result<Option<String>> {
    let bcx = BcContext {
        model,
        stages: stage_names,
    };
    let ls0 = LoadState {
        stage: 0,
        stage_name: &stage_names[0],
        lambda: 0.0,
    };
    let (mut system, q0) = held(model, conditions, stage_names)?;
    let n_free = system.dofs.n_free();
    if n_free == 0 {
        return Ok(None);
    }
    if contact || stabilised {
        return Ok(Some(format!(
            "support not checked: {} can hold what the conditions leave free",
            if contact { "contact" } else { "stabilisation" }
        )));
    }
    if n_free > CHECK_FACTOR_LIMIT {
        return Ok(Some(format!(
            "support not checked: {n_free} free DOFs (the start tangent is factorised up to {CHECK_FACTOR_LIMIT})"
        )));
    }
    let n = model.n_dofs();
    let mut r = vec![0.0; n];
    let mut f = vec![0.0; n];
    system.assemble(model, &q0, &mut r, true);
    {
        let mut sink = system.sink();
        for c in conditions {
            c.loads(&bcx, &ls0, &q0, &mut f, Some(&mut sink));
        }
    }
    finite_start(model, &q0, &r, &f, &system.k.values).map_err(Error::model)?;
    let symmetric = conditions.iter().all(|c| c.symmetric());
    let mut linear = settings.linear.instantiate_for(&crate::linear::SystemKind {
        n_free,
        filament_contact: false,
    });
    if linear.matrix_free() {
        return Ok(Some(
            "support not checked: the linear solver does not factorise the tangent".into(),
        ));
    }
    let unsupported = |e: crate::linear::LinearError| {
        Error::model(format!(
            "the structure is not supported: the tangent at the start is singular ({e}); fix or hold every filament and rigid body, e.g. with a Clamp"
        ))
    };
    linear.analyse(&system.k, symmetric).map_err(unsupported)?;
    linear.factorize(&system.k).map_err(unsupported)?;
    // A factor of a singular tangent may come out of round-off without a zero pivot: solve for
    // a unit load on every free DOF and check the solution reproduces it.
    let b = vec![1.0; n_free];
    let mut x = b.clone();
    linear.solve(&mut x).map_err(unsupported)?;
    let mut kx = vec![0.0; n_free];
    system.k.mul_vec(&x, &mut kx);
    let misfit = kx
        .iter()
        .zip(&b)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    if !(misfit <= SUPPORT_MISFIT) {
        return Err(Error::model(format!(
            "the structure is not supported: the tangent at the start is singular (a unit load on every free DOF is reproduced only to {misfit:.1e}); fix or hold every filament and rigid body, e.g. with a Clamp"
        )));
    }
    Ok(None)
}

/// Largest misfit |K x − b|∞ of the start tangent's solve for a unit load b accepted as
/// support (a singular tangent's solve misses by orders of magnitude more, or is not finite).
const SUPPORT_MISFIT: f64 = 1e-3;
