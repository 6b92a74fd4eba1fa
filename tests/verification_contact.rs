//! Verification of contact with rigid tools against computed oracles: load balance and
//! penetration on a plane; the capstan equation e^{μθ} for θ = π/2, π, 2π; the frictionless
//! cases; swapping the law in the scenario alone.

mod common;
use common::*;
use std::f64::consts::PI;

// Gold values (see `common::gold`; read with `TELA_GOLD=print`). Relative tolerance 10⁻⁴:
// the contact cases converge to the force tolerance like the beams', but their figures also
// depend on the contact status and on the penetration of a regularised law, which shift more
// with another machine's round-off than a beam's deflection does.
const CONTACT_TOL: f64 = 1e-4;
const GOLD_PLANE_FZ: f64 = 9.999999999999108;
const GOLD_PLANE_PEN: f64 = 0.000851256530758765;
const GOLD_CAPSTAN: [f64; 3] = [1.5942568529712404, 2.5691071368764344, 6.477032608946795];
const GOLD_CROSSING: f64 = 0.05207379190343859;
const GOLD_PARALLEL_PEN: f64 = 0.00034158911963677596;
const GOLD_COMPRESSION: f64 = 1157.320479047982;
const GOLD_COIL: f64 = 0.20054072080766802;
const GOLD_AUGMENTED: f64 = 0.05212499135615214;
const GOLD_AUGMENTED_PASSES: usize = 3;

fn contact_summary(r: &tela::core::run::RunResult) -> &tela::core::contact::ContactReport {
    r.summary
        .contact
        .last()
        .expect("contact figures in the summary")
}

/// The plane carries the whole distributed load within 0.5 %, and the penetration stays below
/// 1 % of the radius.
#[test]
fn filament_pressed_on_a_plane_is_carried_by_it() {
    let r = run("scenarios/verification/contact_plane.ron");
    let load = 1.0 * 10.0;
    let fz = -last(&r, "floor.Fz");
    assert!(
        (fz / load - 1.0).abs() < 0.005,
        "plane reaction {fz} vs load {load}"
    );
    let c = contact_summary(&r);
    assert!(
        c.max_penetration_ratio < 0.01,
        "penetration {} r",
        c.max_penetration_ratio
    );
    assert!(c.active > 0 && (c.normal_force / load - 1.0).abs() < 0.005);
    gold(
        "contact_plane: plane reaction",
        fz,
        GOLD_PLANE_FZ,
        CONTACT_TOL,
    );
    gold(
        "contact_plane: deepest penetration",
        c.max_penetration_ratio,
        GOLD_PLANE_PEN,
        CONTACT_TOL,
    );
}

/// The capstan scenario with the wrap angle θ: nodes placed so that the chords of length ≈ 0.2
/// touch the cylinder, the pulled end moved along its lead.
fn capstan(theta: f64, law: Option<&str>, tag: &str) -> (f64, tela::core::run::RunResult) {
    let (r_cyl, r_fil, lead) = (10.0f64, 0.1f64, 5.0f64);
    let elements = ((theta * (r_cyl + r_fil) + 2.0 * lead) / 0.2).round() as usize;
    // The pulled end leaves along the tangent of the wrap at θ: (−sin θ, 0, −cos θ) for a wrap
    // starting at (R, 0, 0) and turning about +y.
    let t = [-theta.sin(), 0.0, -theta.cos()];
    let clean = |v: f64| if v.abs() < 1e-12 { 0.0 } else { v };
    let pull = format!(
        "translation: ({:e}, 0, {:e}), translation_stage: \"slide\"",
        clean(0.3 * t[0]),
        clean(0.3 * t[2])
    );
    let elements_s = format!("elements: {elements}, radius: 0.1");
    let angle_s = format!("angle: {theta:e}");
    let mut subs: Vec<(&str, &str)> = vec![
        ("elements: 209, radius: 0.1", &elements_s),
        ("angle: 3.141592653589793", &angle_s),
        (
            "translation: (0, 0, 0.3), translation_stage: \"slide\"",
            &pull,
        ),
    ];
    if let Some(l) = law {
        subs.push((
            "PenaltyCoulomb(penalty: Auto, regularisation: 0.01, friction: 0.3, slip_length: 0.01, transition: Sharp)",
            l,
        ));
    }
    let r = run_modified("scenarios/verification/capstan.ron", &subs, tag);
    let t_out = last(&r, "pull.Fx") * t[0] + last(&r, "pull.Fz") * t[2];
    let t_in = last(&r, "hold.Fz");
    let _ = r_fil;
    (t_out / t_in, r)
}

#[test]
fn capstan_ratio_is_exp_mu_theta() {
    for theta in [PI / 2.0, PI, 2.0 * PI] {
        let (ratio, r) = capstan(theta, None, &format!("theta{:.0}", theta * 100.0));
        let expect = (0.3 * theta).exp();
        println!("θ = {theta:.4}: T_out/T_in = {ratio:.4} (e^μθ = {expect:.4})");
        let kept = GOLD_CAPSTAN[[PI / 2.0, PI, 2.0 * PI]
            .iter()
            .position(|&t| t == theta)
            .unwrap()];
        gold(
            &format!("capstan θ = {theta:.4}: ratio"),
            ratio,
            kept,
            CONTACT_TOL,
        );
        assert!(
            (ratio / expect - 1.0).abs() < 0.03,
            "θ = {theta}: ratio {ratio} vs {expect}"
        );
        let c = contact_summary(&r);
        assert_eq!(c.sticking, 0, "the whole wrap must slide");
        assert!(
            c.max_penetration_ratio < 0.01,
            "penetration {} r",
            c.max_penetration_ratio
        );
    }
}

/// The smooth stick-to-slip transition (`transition: Smooth`, the default; the capstan
/// scenario names the return mapping, `Sharp`, whose figures the gold values keep) gives the
/// same capstan: a wrap
/// that slides saturates its friction at μ f_N, so that T_out/T_in = e^{μθ} within 3 % and
/// within 0.5 % of the return mapping's ratio (the kept gold values of the test above; at
/// 2π the smooth law's is 0.2 % above it).
#[test]
fn smooth_friction_capstan_is_the_return_mappings() {
    let law = "PenaltyCoulomb(penalty: Auto, regularisation: 0.01, friction: 0.3, slip_length: 0.01, transition: Smooth)";
    for (theta, sharp) in [(PI, GOLD_CAPSTAN[1]), (2.0 * PI, GOLD_CAPSTAN[2])] {
        let (ratio, r) = capstan(theta, Some(law), &format!("smooth{:.0}", theta * 100.0));
        let expect = (0.3 * theta).exp();
        println!("smooth θ = {theta:.4}: T_out/T_in = {ratio:.5} (return mapping {sharp:.5}, e^μθ = {expect:.4})");
        assert!(
            (ratio / expect - 1.0).abs() < 0.03,
            "θ = {theta}: ratio {ratio} vs {expect}"
        );
        assert!(
            (ratio / sharp - 1.0).abs() < 5e-3,
            "θ = {theta}: ratio {ratio} vs the return mapping's {sharp}"
        );
        assert!(contact_summary(&r).max_penetration_ratio < 0.01);
    }
}

/// Without friction the tension is the same on both sides (within 1 %), whichever law: the
/// regularised penalty with μ = 0 or the linear penalty — chosen in the scenario alone.
#[test]
fn frictionless_capstan_transmits_the_tension_unchanged() {
    for (law, tag) in [
        (
            "PenaltyCoulomb(penalty: Auto, regularisation: 0.01, friction: 0)",
            "mu0",
        ),
        ("LinearPenalty(penalty: Auto)", "linear"),
    ] {
        let (ratio, _) = capstan(PI, Some(law), tag);
        println!("{law}: T_out/T_in = {ratio:.5}");
        assert!((ratio - 1.0).abs() < 0.01, "{law}: ratio {ratio}");
    }
}

/// Crossed simply-supported filaments pushed together by δ at the ends of the upper one: each
/// carries the contact force F_c at mid-span, δ = 2 F_c L³/(48 EI), so F_c = 24 EI δ / L³
/// (within 1 %); the pins and the pushed ends share it equally; penetration below 1 % r.
#[test]
fn crossing_filaments_share_the_load_as_crossed_beams() {
    let r = run("scenarios/verification/crossing_filaments.ron");
    let ei = 276000.0 * PI * 0.1f64.powi(4) / 4.0;
    let fc = 24.0 * ei * 0.1 / 1000.0;
    let total = last(&r, "contact.normal_force");
    assert!(
        (total / fc - 1.0).abs() < 0.01,
        "contact force {total} vs crossed-beam theory {fc}"
    );
    gold(
        "crossing_filaments: contact force",
        total,
        GOLD_CROSSING,
        CONTACT_TOL,
    );
    let (la, lb) = (last(&r, "lower_a.Fz"), last(&r, "lower_b.Fz"));
    let (ua, ub) = (-last(&r, "upper_a.Fz"), -last(&r, "upper_b.Fz"));
    for v in [la, lb, ua, ub] {
        assert!(
            (v / (total / 2.0) - 1.0).abs() < 1e-3,
            "asymmetric: {la} {lb} {ua} {ub} vs {}",
            total / 2.0
        );
    }
    assert!(last(&r, "contact.max_penetration") < 0.01);
}

/// The same crossed beams with sliding elements (`point: Closest`): the crossing is one
/// crossing element, whose sections on both beams are the closest ones, found at every
/// evaluation, and whose force is the law's line load integrated over the crossing's gap
/// profile g(u) = g₀ + κu² along the bisector. It carries the crossed-beam force 24 EI δ / L³
/// within 1 %; its penetration is the point law's for that force — computed here in closed
/// form for the regularised penalty's quadratic zone, F = (8/15) ε a⁵ / (g_r √κ), a² = −g₀,
/// with the profile of two straight axes crossing at a right angle: sections moved by δᴵ, δᴶ
/// along their axes are √(δᴵ² + δᴶ²) apart across the normal n, whose tilt n_x = δᴵ/ρ out of
/// I's section plane shortens I's support rᴵ√(1 − n_x²) (J's alike), so that the gap grows by
/// (δᴵ² + δᴶ²)(1 + r/ρ)/(2ρ), ρ = rᴵ + rᴶ; along the bisector δᴵ = δᴶ = √2 u, κ = 2(1 + r/ρ)/ρ
/// (the element measures κ from the gaps beside the crossing) — within 1 %; and the in-plane
/// reactions are at the solve's tolerance, below 10⁻⁵ of the vertical ones (the fixed
/// elements' sampling of the crossing along I leaves up to 0.3 %: its cogging).
#[test]
fn sliding_elements_carry_the_crossed_beam_force() {
    let r = run_modified(
        "scenarios/verification/crossing_filaments.ron",
        &[("contact: (law:", "contact: (point: Closest, law:")],
        "crossing_closest",
    );
    let ei = 276000.0 * PI * 0.1f64.powi(4) / 4.0;
    let fc = 24.0 * ei * 0.1 / 1000.0;
    let total = last(&r, "contact.normal_force");
    assert!((total / fc - 1.0).abs() < 0.01, "{total} vs {fc}");
    let report = r.summary.contact.last().unwrap();
    assert_eq!(report.elements, 1, "one crossing element");
    // The point law's penetration for the force carried (the quadratic zone: −g₀ < g_r).
    let (eps, g_r, radius, rho) = (276000.0, 0.01 * 0.1, 0.1, 0.2);
    let kappa = 2.0 * (1.0 + radius / rho) / rho;
    let a = (total * 15.0 * g_r * f64::sqrt(kappa) / (8.0 * eps)).powf(0.2);
    assert!(a * a < g_r, "in the quadratic zone");
    let expected = a * a / radius;
    let deepest = last(&r, "contact.max_penetration");
    assert!(
        (deepest / expected - 1.0).abs() < 0.01,
        "penetration {deepest} r vs the point law's {expected} r"
    );
    for c in ["lower_a", "lower_b", "upper_a", "upper_b"] {
        let fz = last(&r, &format!("{c}.Fz")).abs();
        assert!((fz / (total / 2.0) - 1.0).abs() < 1e-3, "{c}: {fz}");
        for a in ["Fx", "Fy"] {
            let f = last(&r, &format!("{c}.{a}")).abs();
            assert!(f < 1e-5 * fz, "{c}.{a} = {f} against Fz {fz}");
        }
    }
}

/// Crossed beams that come into contact within one increment, from 2 r apart (four times the
/// detection margin: the detection at the increment's start sees nothing): the contact found
/// at the increment's end joins it and the increment ends at the crossed beams' equilibrium,
/// F_c = 24 EI δ / L³ within 1 %, the same force as `crossing_filaments.ron`'s, whose filaments
/// start touching, and its penetration below 1 % r. Without that detection
/// (`new_pair_detections: 0`) the increment ends with the upper filament one radius through
/// the lower one and no contact force: what the next increment's detection would find.
#[test]
fn contact_made_within_an_increment_is_found_at_its_end() {
    let rel = "scenarios/verification/crossing_filaments_approach.ron";
    let r = run(rel);
    let ei = 276000.0 * PI * 0.1f64.powi(4) / 4.0;
    let fc = 24.0 * ei * 0.1 / 1000.0;
    let total = last(&r, "contact.normal_force");
    assert!(
        (total / fc - 1.0).abs() < 0.01,
        "contact force {total} vs crossed-beam theory {fc}"
    );
    assert!(
        (total / GOLD_CROSSING - 1.0).abs() < 1e-3,
        "{total} against the touching start's {GOLD_CROSSING}"
    );
    assert!(last(&r, "contact.max_penetration") < 0.01);
    assert!((last(&r, "lower_a.Fz") - total / 2.0).abs() < 1e-3 * total);
    let unseen = run_modified(
        rel,
        &[("spacing: 0.5)", "spacing: 0.5, new_pair_detections: 0)")],
        "unseen",
    );
    assert_eq!(last(&unseen, "contact.normal_force"), 0.0);
    assert!(last(&unseen, "lower_a.Fz").abs() < 1e-9);
}

/// Parallel filaments pressed together by a line load on the upper one: the whole load goes
/// through contact (within 0.5 %), contact is active along the whole length (one element per
/// radius of length), penetration below 1 % r.
#[test]
fn parallel_filaments_carry_the_load_along_their_length() {
    let r = run("scenarios/verification/parallel_filaments.ron");
    let load = 0.01 * 10.0;
    let f = last(&r, "contact.normal_force");
    assert!(
        (f / load - 1.0).abs() < 0.005,
        "contact force {f} vs load {load}"
    );
    gold(
        "parallel_filaments: deepest penetration",
        last(&r, "contact.max_penetration"),
        GOLD_PARALLEL_PEN,
        CONTACT_TOL,
    );
    assert!((last(&r, "lower_a.Fz") + last(&r, "lower_b.Fz") - load).abs() < 1e-6 * load);
    let c = contact_summary(&r);
    assert!(
        c.active as f64 >= 0.95 * 10.0 / 0.1,
        "{} active elements over a length of 100 radii",
        c.active
    );
    assert!(c.max_penetration_ratio < 0.01);
}

/// A twisted pair (one full turn, then pulled): the strands' axes never come closer than
/// 2r (1 % tolerance) and touch (within 1 % of 2r) along at least 80 % of the length — read
/// off the centrelines, independently of the contact engine's own figures.
#[test]
fn twisted_pair_stays_in_contact_without_interpenetration() {
    let r = run("scenarios/verification/twisted_pair.ron");
    let m = &r.model;
    let (a, b) = (&m.filaments[0], &m.filaments[1]);
    let radius = a.section.radius;
    // Distance from each node of strand a to the polyline of strand b.
    let nb: Vec<_> = (0..b.n_nodes)
        .map(|i| m.position(&r.q, b.first_node + i))
        .collect();
    let mut touching = 0;
    let mut closest = f64::INFINITY;
    for i in 0..a.n_nodes {
        let x = m.position(&r.q, a.first_node + i);
        let d = nb
            .windows(2)
            .map(|s| {
                let e = s[1] - s[0];
                let t = ((x - s[0]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                (x - (s[0] + e * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        closest = closest.min(d);
        if (d / (2.0 * radius) - 1.0).abs() < 0.01 {
            touching += 1;
        }
    }
    println!(
        "twisted pair: closest axes {closest:.6} (2r = {}), touching at {touching} of {} nodes",
        2.0 * radius,
        a.n_nodes
    );
    assert!(
        closest > 2.0 * radius * 0.99,
        "axes {closest} apart: interpenetration beyond 1 % r"
    );
    assert!(
        touching as f64 >= 0.8 * a.n_nodes as f64,
        "in contact at {touching} of {} nodes",
        a.n_nodes
    );
    let c = contact_summary(&r);
    assert!(c.max_penetration_ratio < 0.01 && c.active > 80, "{c:?}");
    // The pull stage ended with both strands in tension.
    assert!(last(&r, "end_a.Fx") > 0.0 && last(&r, "end_b.Fx") > 0.0);
}

/// Transverse compression between a fixed floor and a moving rigid plane: the planes carry equal
/// and opposite forces, and the force follows the affine flattening of the section in series
/// with the two contacts: F = (π L E / 4)(δ − 2 g(F/L)), uniaxial stress across the section and
/// g the penetration the law gives for the line load F/L (solved here by fixed point).
#[test]
fn compression_between_planes_flattens_the_section() {
    let r = run("scenarios/verification/compression_between_planes.ron");
    let (e, len, radius) = (276000.0f64, 2.0f64, 0.1f64);
    let (eps, g0) = (10.0 * e, 0.01 * radius);
    let gap_for = |p: f64| {
        let g = (2.0 * g0 * p / eps).sqrt();
        if g < g0 {
            g
        } else {
            p / eps + g0 / 2.0
        }
    };
    let floor = r.probe("floor.Fz").unwrap();
    let press = r.probe("press.Fz").unwrap();
    let mut previous = 0.0;
    for (i, rec) in r.records.iter().enumerate() {
        // Initial interpenetrations of 10⁻⁵ on each side add to the imposed δ.
        let delta = 0.004 * rec.lambda + 2e-5;
        let mut f = PI * len * e * delta / 4.0;
        for _ in 0..200 {
            f = PI * len * e * (delta - 2.0 * gap_for(f / len)) / 4.0;
        }
        let got = press[i];
        println!("λ = {:.2}: F = {got:.3} (oracle {f:.3})", rec.lambda);
        assert!(
            (got / f - 1.0).abs() < 0.02,
            "λ = {}: F = {got} vs {f}",
            rec.lambda
        );
        assert!(
            (floor[i] + press[i]).abs() < 1e-9 * got,
            "planes out of balance"
        );
        assert!(got > previous, "force must grow with the compression");
        previous = got;
    }
    gold(
        "compression_between_planes: force",
        previous,
        GOLD_COMPRESSION,
        CONTACT_TOL,
    );
}

/// Smallest distance between the axis of the coil at each node and the axis one turn further
/// (nodes `turn ± turn/4` ahead), and how many nodes are within 1 % of touching.
fn coil_clearance(r: &tela::core::run::RunResult, turn: usize) -> (f64, usize) {
    let m = &r.model;
    let f = &m.filaments[0];
    let x: Vec<_> = (0..f.n_nodes)
        .map(|i| m.position(&r.q, f.first_node + i))
        .collect();
    let radius = f.section.radius;
    let (mut closest, mut touching) = (f64::INFINITY, 0);
    for i in 0..x.len() {
        let lo = i + turn - turn / 4;
        let hi = (i + turn + turn / 4).min(x.len() - 1);
        if lo >= hi {
            continue;
        }
        let d = (lo..hi)
            .map(|j| {
                let e = x[j + 1] - x[j];
                let t = ((x[i] - x[j]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                (x[i] - (x[j] + e * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        closest = closest.min(d);
        if d < 2.0 * radius * 1.01 {
            touching += 1;
        }
    }
    (closest, touching)
}

/// Self-contact: a three-turn spring compressed beyond the closing of its clearance. With
/// self-contact its turns touch without interpenetrating (axes ≥ 2r − 1 % r apart); without it,
/// the same compression drives them into each other — so it is self-contact that holds them.
#[test]
fn compressed_coil_turns_are_held_apart_by_self_contact() {
    let r = run("scenarios/verification/coil_self_contact.ron");
    let (closest, touching) = coil_clearance(&r, 80);
    println!("coil with self-contact: closest axes {closest:.5}, {touching} nodes touching");
    assert!(
        closest > 0.2 * 0.99,
        "turns interpenetrate: axes {closest} apart"
    );
    assert!(touching > 0, "the turns must touch");
    gold(
        "coil_self_contact: closest axes",
        closest,
        GOLD_COIL,
        CONTACT_TOL,
    );
    assert!(contact_summary(&r).active > 0);
    let free = run_modified(
        "scenarios/verification/coil_self_contact.ron",
        &[("self_contact: true", "self_contact: false")],
        "noself",
    );
    let (closest_free, _) = coil_clearance(&free, 80);
    println!("coil without self-contact: closest axes {closest_free:.5}");
    assert!(
        closest_free < 0.2 * 0.99,
        "without self-contact the turns should interpenetrate ({closest_free})"
    );
}

/// Augmented-Lagrangian passes against a computed oracle. With the soft penalty alone the
/// crossing penetrates p ≈ 5 % r and the beams carry F = k_s (δ − p), k_s = 24 EI / L³; the
/// penalty's stiffness at the crossing is then k_p = F / p. Each Uzawa pass solves the same
/// springs in series with the multiplier of the last one, so that the penetration contracts by
/// k_s / (k_s + k_p) per pass (within 30 %: the regularised law is not quite linear); the
/// passes stop below the tolerance 10⁻⁴ r, where the force is the crossed-beam oracle's
/// (within 1 %, as with the stiff penalty) and the penalty no longer shows.
#[test]
fn augmented_passes_remove_the_penalty_penetration_at_the_predicted_rate() {
    let rel = "scenarios/verification/crossing_filaments_augmented.ron";
    let soft = run_modified(
        rel,
        &[("augmentation: (tolerance: 1e-4, passes: 10),", "")],
        "no_augmentation",
    );
    let ei = 276000.0 * PI * 0.1f64.powi(4) / 4.0;
    let (delta, ks) = (0.1, 24.0 * ei / 1000.0);
    let c = contact_summary(&soft);
    let p = c.max_penetration_ratio * 0.1;
    assert!(p > 0.03 * 0.1, "the soft penalty penetrates {p}");
    let f = c.normal_force;
    assert!(
        (f / (ks * (delta - p)) - 1.0).abs() < 0.01,
        "soft penalty: force {f} vs k_s (δ − p) = {}",
        ks * (delta - p)
    );
    let rate = ks / (ks + f / p);

    let r = run(rel);
    let passes: Vec<usize> = r.records.iter().map(|x| x.augmentation).collect();
    let depth: Vec<f64> = r
        .records
        .iter()
        .map(|x| r.summary.contact[x.step - 1].max_penetration_ratio)
        .collect();
    let first = passes
        .iter()
        .position(|&k| k == 1)
        .expect("augmented passes");
    assert_eq!(
        first,
        soft.records.len(),
        "passes start at the end of the load"
    );
    assert!(passes[first..].iter().zip(1..).all(|(&k, i)| k == i));
    assert!(passes.len() - first >= 2, "passes {passes:?}");
    for w in depth[first - 1..].windows(2) {
        let ratio = w[1] / w[0];
        assert!(
            (ratio / rate - 1.0).abs() < 0.3,
            "contraction {ratio} per pass vs k_s/(k_s + k_p) = {rate} ({depth:?})"
        );
    }
    let c = contact_summary(&r);
    assert!(c.max_penetration_ratio < 1e-4, "{depth:?}");
    assert!(
        depth[depth.len() - 2] >= 1e-4,
        "one pass more than needed: {depth:?}"
    );
    let fc = ks * delta;
    assert!(
        (c.normal_force / fc - 1.0).abs() < 0.01,
        "augmented: force {} vs crossed-beam theory {fc}",
        c.normal_force
    );
    gold(
        "crossing_filaments_augmented: force",
        c.normal_force,
        GOLD_AUGMENTED,
        CONTACT_TOL,
    );
    assert_eq!(
        passes.len() - first,
        GOLD_AUGMENTED_PASSES,
        "gold value: passes"
    );
}
