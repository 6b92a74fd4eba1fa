//! Gap reductions across increments, on the contact engine itself: two crossing filaments, the
//! upper one 0.5 r deep in the lower one.
//!
//! **The gradual reduction's ratchet** (`Gradual(ratchet: true)`, Δg_red = 0.1 r).
//! The paper's g_ini is the gap at each increment's start: when other forces push the pair
//! 0.2 r deeper between two increments, the next increment starts from the deeper gap and
//! asks again for only Δg_red — the deepening is forgiven. With the ratchet the pair's target,
//! the zero-force gap of its last converged increment (−0.5 r + 0.1 r = −0.4 r), stays: the
//! next increment starts from −0.4 r, and the law sees the whole excess. A pair that separated
//! faster than asked starts from where it is (the ratchet never deepens a target).
//!
//! **The closing stage** (`StageContact::Closing`, the relaxation's `relaxation: Closing`, the default): a
//! pair first seen at λ₀ with deepest gap g₀ is allowed g₀ (1 − λ)/(1 − λ₀) — a function of λ,
//! kept from the pair's first sight whatever the gap does, zero at the stage's end.
//!
//! **Augmented-Lagrangian shifts** (`contact.augmentation`) carried over a change of keys.

use tela::core::bc::LoadState;
use tela::core::contact::ContactEngine;

const R: f64 = 0.1;

/// The single stage's load state at λ.
fn load(lambda: f64) -> LoadState<'static> {
    LoadState {
        stage: 0,
        stage_name: "load",
        lambda,
    }
}

fn scenario(ratchet: bool) -> tela::core::scenario::Scenario {
    crossing(
        5.0,
        20,
        0.05,
        &format!("(law: PenaltyCoulomb(penalty: Auto, regularisation: 0.01), spacing: 0.5, gap: Gradual(max_reduction: 0.01, ratchet: {ratchet}))"),
    )
}

/// Two filaments of radius R crossing at a right angle: "lower" along y at z = −0.1, "upper"
/// along x at z = `upper_z`, each 2 × `half` long in `elements` elements, with `contact`.
fn crossing(
    half: f64,
    elements: usize,
    upper_z: f64,
    contact: &str,
) -> tela::core::scenario::Scenario {
    two_filaments(
        (
            &format!("(0, -{half}, -0.1)"),
            &format!("(0, {half}, -0.1)"),
        ),
        (
            &format!("(-{half}, 0, {upper_z})"),
            &format!("({half}, 0, {upper_z})"),
        ),
        elements,
        contact,
    )
}

/// Filaments "lower" and "upper" of radius R, each straight from its first point to its second
/// in `elements` elements, with `contact`, loaded by a ramp.
fn two_filaments(
    (lower_from, lower_to): (&str, &str),
    (upper_from, upper_to): (&str, &str),
    elements: usize,
    contact: &str,
) -> tela::core::scenario::Scenario {
    tela::init();
    let text = format!(
        r#"Scenario(
    title: "two filaments",
    topology: Explicit(filaments: [
        (name: "lower", from: {lower_from}, to: {lower_to}, elements: {elements}, radius: {R}),
        (name: "upper", from: {upper_from}, to: {upper_to}, elements: {elements}, radius: {R}),
    ]),
    material: StVenantKirchhoff(young: 276000.0, poisson: 0.3),
    beam: EnhancedDirectorBeam(),
    contact: {contact},
    load: Ramp(increments: 10),
)"#
    );
    tela::core::scenario::parse(&text, std::path::Path::new("two_filaments.ron")).unwrap()
}

/// An engine of the relaxation's kind — standard contact, crossings sampled to ε = 0.5 % r,
/// moved zones replaced if `replace` — with the elements detected at `q` for the increment
/// 0 → 0.1.
fn replacing_engine<'s>(
    settings: &'s tela::core::contact::ContactSettings,
    model: &tela::core::model::Model,
    names: &[String],
    q: &[f64],
    replace: bool,
) -> ContactEngine<'s> {
    let mut engine = ContactEngine::new(settings, 276000.0, model, names).unwrap();
    engine.set_stage_contact(tela::core::load::StageContact::Standard);
    engine.crossing_sampling = Some(0.005);
    engine.replace_moved_zones = replace;
    engine.detect(model, q, &load(0.0), &load(0.1), names);
    engine
}

/// The deepest reference gap g_ini of the elements built from `q` for the increment 0 → 0.1.
fn deepest_reference(
    engine: &mut ContactEngine,
    model: &tela::core::model::Model,
    q: &[f64],
) -> f64 {
    deepest_in(engine, model, q, 0.0, 0.1)
}

/// The same for the increment λ₀ → λ₁.
fn deepest_in(
    engine: &mut ContactEngine,
    model: &tela::core::model::Model,
    q: &[f64],
    l0: f64,
    l1: f64,
) -> f64 {
    let names = vec!["load".to_string()];
    engine.detect(model, q, &load(l0), &load(l1), &names);
    assert!(
        !engine.elements.is_empty(),
        "the filaments must be in contact"
    );
    engine
        .elements
        .iter()
        .map(|e| e.g_initial)
        .fold(f64::INFINITY, f64::min)
}

/// The upper filament moved down by `dz`.
fn lowered(model: &tela::core::model::Model, q: &[f64], dz: f64) -> Vec<f64> {
    let mut q = q.to_vec();
    let f = model
        .filaments
        .iter()
        .position(|f| f.name == "upper")
        .unwrap();
    let fil = &model.filaments[f];
    let p = model.layout.per_node;
    for n in fil.first_node..fil.first_node + fil.n_nodes {
        q[n * p + 2] -= dz;
    }
    q
}

fn reference_after_deepening(ratchet: bool, dz: f64) -> f64 {
    let s = scenario(ratchet);
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let mut engine = ContactEngine::new(settings, 276000.0, &model, &["load".to_string()]).unwrap();
    let q0 = model.reference.clone();
    let g0 = deepest_reference(&mut engine, &model, &q0);
    assert!((g0 + 0.5 * R).abs() < 1e-3 * R, "start gap {g0}");
    // The increment converges where it started (the pair held there by other forces).
    engine.commit();
    deepest_reference(&mut engine, &model, &lowered(&model, &q0, dz))
}

#[test]
fn a_deepened_pair_keeps_its_target() {
    // Pushed 0.2 r deeper between increments: −0.7 r at the next start.
    let paper = reference_after_deepening(false, 0.2 * R);
    assert!(
        (paper + 0.7 * R).abs() < 1e-3 * R,
        "without the ratchet: {paper}"
    );
    let ratchet = reference_after_deepening(true, 0.2 * R);
    assert!(
        (ratchet + 0.4 * R).abs() < 1e-3 * R,
        "with the ratchet the reference stays at the last target −0.4 r: {ratchet}"
    );
}

#[test]
fn a_pair_that_separated_faster_starts_where_it_is() {
    // Lifted 0.3 r (beyond the asked 0.1 r): −0.2 r at the next start, with or without.
    for ratchet in [false, true] {
        let g = reference_after_deepening(ratchet, -0.3 * R);
        assert!((g + 0.2 * R).abs() < 1e-3 * R, "ratchet {ratchet}: {g}");
    }
}

#[test]
fn closing_allows_a_shrinking_share_of_the_first_penetration() {
    use tela::core::load::StageContact;
    let s = scenario(false);
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let mut engine = ContactEngine::new(settings, 276000.0, &model, &["load".to_string()]).unwrap();
    engine.set_stage_contact(StageContact::Closing);
    let q0 = model.reference.clone();
    // First sight, increment 0 → ¼: three quarters of −0.5 r allowed at its end.
    let a = deepest_in(&mut engine, &model, &q0, 0.0, 0.25);
    assert!((a + 0.375 * R).abs() < 1e-3 * R, "{a}");
    engine.commit();
    // ¼ → ½, the pair pushed 0.2 r deeper meanwhile: the allowance is still from the first
    // sight, −0.5 r × ½ (the deepening is not forgiven).
    let b = deepest_in(
        &mut engine,
        &model,
        &lowered(&model, &q0, 0.2 * R),
        0.25,
        0.5,
    );
    assert!((b + 0.25 * R).abs() < 1e-3 * R, "{b}");
    engine.commit();
    // The stage's last increment: nothing allowed, standard contact.
    let c = deepest_in(&mut engine, &model, &q0, 0.5, 1.0);
    assert!(c.abs() < 1e-12 * R, "{c}");
    // A pair the stage sees first at λ₀ = ½ shrinks over the rest: after a new stage starts,
    // the memory is gone and the pair is first seen again.
    engine.set_stage_contact(StageContact::Standard);
    engine.set_stage_contact(StageContact::Closing);
    let d = deepest_in(&mut engine, &model, &q0, 0.5, 0.75);
    assert!((d + 0.25 * R).abs() < 1e-3 * R, "{d}");
}

/// `WeaveDrivenOverlap` applies eq. (10) only where the sections overlap: at the crossing of a
/// 2 × 2 plain weave's superimposed yarns (axes intersecting) it gives the weave's vertical
/// normal like `WeaveDriven`; for the same pair with the centres 2.5 r apart across the
/// crossing (side by side, not touching) it gives the standard normal, where `WeaveDriven`
/// still gives e_z and so a 2r-deep "penetration".
#[test]
fn overlap_policy_is_vertical_only_for_overlapping_sections() {
    use nalgebra::Vector3;
    use tela::core::contact::{ContactElementGeometry, NormalDirectionPolicy};
    use tela::plugins::contact::{WeaveDriven, WeaveDrivenOverlap};
    tela::init();
    let text = r#"Scenario(
    title: "overlap",
    topology: PlainWeave(warp: 2, weft: 2, spacing: 2.0, filaments_per_yarn: 1, filament_radius: 0.1, element_length: 0.1),
    material: StVenantKirchhoff(young: 276000.0, poisson: 0.3),
    beam: EnhancedDirectorBeam(),
    load: Ramp(increments: 1),
)"#;
    let s = tela::core::scenario::parse(text, std::path::Path::new("overlap.ron")).unwrap();
    let model = s.build().unwrap();
    let find = |n: &str| model.filaments.iter().position(|f| f.name == n).unwrap();
    let (i, j) = (find("warp0.f0"), find("weft0.f0"));
    // Their crossing in the reference state (both in z = 0), found from the centrelines.
    let xi = |s: f64| model.point_at(&model.reference, i, s);
    let xj = |s: f64| model.point_at(&model.reference, j, s);
    let (mut si, mut sj) = (0.0, 0.0);
    let mut best = f64::INFINITY;
    let n = model.filaments[i].n_nodes - 1;
    for a in 0..=10 * n {
        for b in 0..=10 * n {
            let (sa, sb) = (a as f64 / 10.0, b as f64 / 10.0);
            let d = (xi(sa) - xj(sb)).norm();
            if d < best {
                (best, si, sj) = (d, sa, sb);
            }
        }
    }
    assert!(best < 1e-9, "the yarns' axes cross in z = 0 ({best})");
    let ti = (xi(si + 0.1) - xi(si)).normalize();
    let tj = (xj(sj + 0.1) - xj(sj)).normalize();
    let geometry = |offset: Vector3<f64>| ContactElementGeometry {
        centre_i: xi(si),
        centre_j: xi(si) + offset,
        tangent: ti,
        tangent_i: ti,
        tangent_j: tj,
        filament_i: i,
        filament_j: j,
        abscissa_i: si,
        abscissa_j: sj,
        shift_j: Vector3::zeros(),
    };
    // Superimposed: both give the weave's vertical normal.
    let on = geometry(Vector3::zeros());
    let v = WeaveDriven.normal(&on, &model);
    assert_eq!(v.z.abs(), 1.0);
    assert_eq!(WeaveDrivenOverlap.normal(&on, &model), v);
    // Side by side across the warp's axis, 2.5 r apart: the standard normal (horizontal).
    let across = ti.cross(&Vector3::z()).normalize() * (2.5 * R);
    let beside = geometry(across);
    assert_eq!(WeaveDriven.normal(&beside, &model).z.abs(), 1.0);
    let n = WeaveDrivenOverlap.normal(&beside, &model);
    assert!(
        (n - across.normalize()).norm() < 1e-12,
        "standard normal expected, got {n:?}"
    );
}

/// The filaments of the crossing slid by `dy` along the lower one's axis (y).
fn slid(model: &tela::core::model::Model, q: &[f64], dy: f64) -> Vec<f64> {
    let mut q = q.to_vec();
    let fil = model.filaments.iter().find(|f| f.name == "lower").unwrap();
    let p = model.layout.per_node;
    for n in fil.first_node..fil.first_node + fil.n_nodes {
        q[n * p + 1] += dy;
    }
    q
}

/// Augmented-Lagrangian shifts survive a change of element keys: after a pass at the crossing
/// (0.5 r deep, every element's shift its own penetration), the lower filament slides by one
/// element spacing along its axis, so that the elements' keys (their quantised abscissae) move by
/// one and the crossing's edge reaches a key that carried no shift (it did not penetrate
/// before). Every penetrating element still
/// finds a shift — its own key's or a neighbour's — and none restarts from the plain penalty;
/// the pass's largest shift is kept. A stage that reduces gaps drops them all.
#[test]
fn augmented_shifts_follow_a_pair_that_slid_by_a_spacing() {
    use tela::core::load::StageContact;
    let s = scenario(false);
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let mut engine = ContactEngine::new(settings, 276000.0, &model, &["load".to_string()]).unwrap();
    engine.set_stage_contact(StageContact::Standard);
    assert!(engine.full_law());
    let q0 = model.reference.clone();
    deepest_in(&mut engine, &model, &q0, 0.0, 1.0);
    let mut r = vec![0.0; q0.len()];
    engine.assemble(&q0, &mut r, None);
    let deepest = engine.max_penetration();
    assert!((deepest - 0.5).abs() < 1e-3, "{deepest} r");
    let shifted = engine.augment();
    let before: Vec<i64> = engine.elements.iter().map(|e| e.key.1).collect();
    assert_eq!(
        shifted,
        engine.elements.iter().filter(|e| e.gap < 0.0).count()
    );

    let spacing = 0.5 * R;
    let q1 = slid(&model, &q0, spacing);
    deepest_in(&mut engine, &model, &q1, 1.0, 1.0);
    let after: Vec<i64> = engine.elements.iter().map(|e| e.key.1).collect();
    assert!(
        after.iter().any(|k| !before.contains(k)),
        "the keys moved: {before:?} → {after:?}"
    );
    for el in &engine.elements {
        if el.gap < 0.0 {
            assert!(
                el.shift > 0.0,
                "key {} (keys before {before:?}): no shift at a penetration of {} r",
                el.key.1,
                -el.gap / R
            );
        }
    }
    let top = engine.elements.iter().map(|e| e.shift).fold(0.0, f64::max);
    assert!((top / R - deepest).abs() < 1e-3, "{top}");
    // The separation's reduced gaps: no multipliers.
    engine.set_stage_contact(StageContact::AsConfigured);
    deepest_in(&mut engine, &model, &q1, 0.0, 0.1);
    assert!(engine.elements.iter().all(|e| e.shift == 0.0));
}

/// The final report's geometric check (`ContactEngine::detected_penetration`): a detection at
/// the state asked, its deepest penetration returned, the engine left as it was — its
/// elements, and the history the next detection reads (the ratchet's targets): the next
/// increment's reference gap is the same with or without the check in between.
#[test]
fn the_detected_penetration_leaves_the_engine_as_it_was() {
    let s = scenario(true);
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let names = vec!["load".to_string()];
    let q0 = model.reference.clone();
    let q1 = lowered(&model, &q0, 0.2 * R);
    let run = |check: bool| {
        let mut engine = ContactEngine::new(settings, 276000.0, &model, &names).unwrap();
        deepest_reference(&mut engine, &model, &q0);
        engine.evaluate_all(&q0);
        engine.commit();
        let before: Vec<(f64, f64)> = engine
            .elements
            .iter()
            .map(|e| (e.gap, e.g_initial))
            .collect();
        let detected = check.then(|| engine.detected_penetration(&model, &q1, &load(0.1), &names));
        let after: Vec<(f64, f64)> = engine
            .elements
            .iter()
            .map(|e| (e.gap, e.g_initial))
            .collect();
        assert_eq!(before, after);
        assert!(engine.at_converged());
        (detected, deepest_reference(&mut engine, &model, &q1))
    };
    let (detected, next) = run(true);
    // The upper filament 0.7 r deep at q1, measured afresh.
    let d = detected.unwrap();
    assert!((d - 0.7).abs() < 1e-3, "detected {d} r");
    let (_, unchecked) = run(false);
    assert_eq!(next, unchecked);
    assert!(
        (next + 0.4 * R).abs() < 1e-3 * R,
        "the ratchet's target: {next}"
    );
}

/// **Zones that slid away from their elements** (`ContactEngine::add_new_pairs` in a stage
/// that replaces them, the relaxation's `Stage::replace_moved_zones`). Two filaments of
/// elements one radius long cross at a right angle, touching, the crossing's sampling fine
/// (ε = 0.5 % r). By the converged state the upper one has moved 2√2 r along the bisector of
/// the crossing (along itself and across the lower one, so that the elements' normals,
/// orthogonal to the bisector, see no gap change from it) and the lower one has a bump
/// 0.1 r high 2 r along it, where the filaments now cross: the elements keep their sections,
/// where there is no bump, and see no penetration. A detection there finds the crossing 0.1 r
/// deep, more than 2ε r deeper than any element of the pair within reach: the zone is
/// replaced, and the elements then see what a fresh detection sees (the independent check,
/// `detected_penetration`). A stage that does not replace zones (the loading) keeps its
/// elements; where the filaments have not moved, nothing is replaced.
#[test]
fn a_zone_that_slid_away_from_its_elements_is_replaced() {
    let s = crossing(
        2.0,
        40,
        0.1,
        "(law: PenaltyCoulomb(penalty: Auto, regularisation: 0.01))",
    );
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let names = vec!["load".to_string()];
    let p = model.layout.per_node;
    let q0 = model.reference.clone();
    let mut q1 = q0.clone();
    for fil in &model.filaments {
        for n in fil.first_node..fil.first_node + fil.n_nodes {
            if fil.name == "upper" {
                q1[n * p] += 2.0 * R;
                q1[n * p + 1] += 2.0 * R;
            } else if (q0[n * p + 1] - 2.0 * R).abs() < 1e-9 {
                q1[n * p + 2] += 0.1 * R;
            }
        }
    }
    let run = |replace: bool, q1: &[f64]| {
        let mut engine = replacing_engine(settings, &model, &names, &q0, replace);
        assert!(!engine.elements.is_empty());
        engine.evaluate_all(q1);
        let before = engine.max_penetration();
        let found = engine.add_new_pairs(&model, q1, &q0, &load(0.0), &load(0.1), &names);
        engine.evaluate_all(q1);
        let after = engine.max_penetration();
        let detected = engine.detected_penetration(&model, q1, &load(0.1), &names);
        println!("replaced {found:?}: elements {before} r → {after} r, detected {detected} r");
        (found, before, after, detected)
    };
    let (found, before, after, detected) = run(true, &q1);
    assert!((detected - 0.1).abs() < 0.01, "detected {detected} r");
    assert!(before < 0.01, "the elements' {before} r");
    assert_eq!((found.replaced, found.joined), (1, 0), "{found:?}");
    assert!(
        (after - detected).abs() < 1e-9,
        "{after} against {detected}"
    );
    // The loading's stage keeps its elements.
    let (found, kept, after, _) = run(false, &q1);
    assert_eq!((found.replaced, found.joined), (0, 0));
    assert_eq!((kept, after), (before, before));
    // Where nothing moved, nothing is replaced.
    let (found, before, after, detected) = run(true, &q0);
    assert_eq!((found.replaced, found.joined), (0, 0));
    assert_eq!(before, after);
    assert!((detected - after).abs() < 1e-9);
}

/// **A long zone that slid is replaced whole.** Two parallel filaments side by side along x
/// (40 r long, touching 0.02 r deep, as two macro-filaments of one yarn), their one zone of
/// contact sampled at one element per half radius. By the converged state the upper one has slid
/// 0.5 r along itself — the zone's intermediate geometry, and with it the fresh elements'
/// sections on the lower one, move by 0.25 r — and the lower one has risen 0.1 r at one node
/// of its first quarter (the one nearest a fresh section and furthest from the increment's),
/// into the upper: a dent two elements wide that the increment's elements, on their sections,
/// see 0.098 r deep and the fresh ones 0.113 r. The zone moved: every element
/// of the pair goes and every fresh one comes, so that the pair's elements are a fresh
/// detection's — the same places, weights and gaps — all along the zone, also beyond twice a
/// contact's reach of the dent. (Replaced only within that reach, the zone kept a seam of
/// the increment's elements beside the fresh ones, which the next solve pressed into and the
/// next detection found stale: the 2 × 2 × 7 cell's relaxation cycled so.)
#[test]
fn a_long_zone_that_slid_is_replaced_whole() {
    let s = two_filaments(
        ("(-2, 0, -0.1)", "(2, 0, -0.1)"),
        ("(-2, 0, 0.098)", "(2, 0, 0.098)"),
        40,
        "(law: PenaltyCoulomb(penalty: Auto, regularisation: 0.01), spacing: 0.5)",
    );
    let model = s.build().unwrap();
    let settings = s.contact.as_ref().unwrap();
    let names = vec!["load".to_string()];
    let p = model.layout.per_node;
    let q0 = model.reference.clone();
    let mut q1 = q0.clone();
    let (lower, upper) = (&model.filaments[0], &model.filaments[1]);
    for n in upper.first_node..upper.first_node + upper.n_nodes {
        q1[n * p] += 0.5 * R;
    }
    let engine_at = |q: &[f64], at: &[f64]| {
        let mut engine = replacing_engine(settings, &model, &names, q, true);
        engine.evaluate_all(at);
        engine
    };
    // The dent: at the lower one's node, in its first quarter, nearest a fresh element's
    // section and furthest from the increment's.
    let xs = |e: &ContactEngine| -> Vec<f64> {
        e.elements.iter().map(|e| e.a_location(&q1).x).collect()
    };
    let (kept_x, fresh_x) = (xs(&engine_at(&q0, &q1)), xs(&engine_at(&q1, &q1)));
    let off = |x: f64, at: &[f64]| at.iter().map(|y| (x - y).abs()).fold(f64::MAX, f64::min);
    let dent = (lower.first_node..lower.first_node + lower.n_nodes)
        .filter(|&n| q0[n * p] < -1.0 && q0[n * p] > -1.9)
        .max_by(|&m, &n| {
            let gain = |n: usize| off(q0[n * p], &kept_x) - off(q0[n * p], &fresh_x);
            gain(m).total_cmp(&gain(n))
        })
        .unwrap();
    q1[dent * p + 2] += 0.1 * R;
    let engine_at = |q: &[f64]| engine_at(q, &q1);
    let mut engine = engine_at(&q0);
    let before = engine.max_penetration();
    let found = engine.add_new_pairs(&model, &q1, &q0, &load(0.0), &load(0.1), &names);
    engine.evaluate_all(&q1);
    let fresh = engine_at(&q1);
    let key = |e: &tela::core::contact::element::ContactElement| {
        let x = e.a_location(&q1);
        (x.x, x.y, x.z, e.weight, e.gap)
    };
    let sorted = |e: &ContactEngine| {
        let mut v: Vec<_> = e.elements.iter().map(key).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let (got, want) = (sorted(&engine), sorted(&fresh));
    println!(
        "{} elements, {} fresh; deepest {before} r before, {} r after, {} r fresh",
        got.len(),
        want.len(),
        engine.max_penetration(),
        fresh.max_penetration()
    );
    assert_eq!((found.replaced, found.joined), (1, 0), "{found:?}");
    assert!(want.len() >= 80, "{} elements along 40 r", want.len());
    // The increment's elements far from the dent (their sections 0.25 r from the fresh ones').
    let kept_far = engine_at(&q0)
        .elements
        .iter()
        .filter(|e| e.a_location(&q1).x > 0.0)
        .map(key)
        .collect::<Vec<_>>();
    assert!(
        kept_far.iter().all(|k| !want.contains(k)),
        "the increment's elements differ from the fresh ones"
    );
    assert_eq!(got, want, "the pair's elements are the fresh detection's");
    // The dent, seen deeper by the fresh sampling than by the increment's elements by more
    // than the stale threshold (2ε r, ε = 0.005).
    assert!(
        fresh.max_penetration() > before + 2.0 * 0.005,
        "{} against {before}",
        fresh.max_penetration()
    );
}
