//! Transverse compression (`TransverseCompression`, paper §5.1) and starting from a finished
//! run (`start_from`): the planes' force on one filament against the contact law's oracle,
//! their balance, the loading curve's figures against their definitions; a run started from
//! the quick start keeps its state and the conditions' history; a missing start run and a
//! different topology are refused with what to do; the quick start's cell compressed to half
//! its thickness (issue 12) and, under its own holding, towards its maximum compaction.

mod common;
use common::compression::{check_curve, check_half_thickness_at_rest};
use common::*;
use std::f64::consts::PI;
use std::path::Path;
use tela::core::run::RunOptions;
use tela::plugins::load::transverse_compression::read_curve;

/// The compression oracle of `compression_between_planes.ron` (tests/verification_contact.rs):
/// F = (π L E / 4)(δ − 2 g(F/L)), g the penetration the regularised penalty gives for the line
/// load F/L, solved by fixed point.
fn flattening_force(delta: f64, len: f64, e: f64, eps: f64, g0: f64) -> f64 {
    let gap_for = |p: f64| {
        let g = (2.0 * g0 * p / eps).sqrt();
        if g < g0 {
            g
        } else {
            p / eps + g0 / 2.0
        }
    };
    let mut f = PI * len * e * delta / 4.0;
    for _ in 0..200 {
        f = PI * len * e * (delta - 2.0 * gap_for(f / len)) / 4.0;
    }
    f
}

/// One filament between the planes the load case places at its section's extreme heights:
/// the force follows the oracle within 2 % at every step, the planes balance to what the
/// solver's residual allows, and the curve's gap, compaction, pressure and fibre volume
/// fraction are those of their definitions.
#[test]
fn transverse_compression_of_a_filament_follows_the_contact_law() {
    let rel = "scenarios/verification/transverse_compression_filament.ron";
    let dir = out_dir("compression_filament");
    let r = tela::run_file(&root().join(rel), &dir, &RunOptions::default()).unwrap();
    assert!(r.converged(), "{:?}", r.summary.message);
    let (e, len, radius, area) = (276000.0f64, 2.0f64, 0.1f64, 0.4f64);
    let (h0, closure) = (2.0 * radius, 0.02 * 2.0 * radius);
    let curve = read_curve(&dir.join("compression.csv")).unwrap();
    assert_eq!(curve.len(), r.records.len());
    let top = r.probe("top.Fz").unwrap();
    let bottom = r.probe("bottom.Fz").unwrap();
    let n_nodes = r.model.n_nodes() as f64;
    let mut previous = 0.0;
    // The release before the planes move (`release`, default 2 increments): the filament
    // placed between them is at rest already, the curve's first rows at compaction 0.
    let released = r
        .records
        .iter()
        .take_while(|rec| rec.stage_name == "compression release")
        .count();
    assert_eq!(released, 2);
    for row in &curve[..released] {
        assert!(row.compaction == 0.0 && row.gap == h0 && row.top_force.abs() < 1e-9);
    }
    for (i, (row, rec)) in curve.iter().zip(&r.records).enumerate().skip(released) {
        assert_eq!(rec.stage_name, "compression");
        let f = flattening_force(closure * rec.lambda, len, e, 10.0 * e, 0.01 * radius);
        println!(
            "λ = {:.2}: F = {:.3} (oracle {f:.3})",
            rec.lambda, row.top_force
        );
        assert!(
            (row.top_force / f - 1.0).abs() < 0.02,
            "step {}: {} vs {f}",
            row.step,
            row.top_force
        );
        // The curve's forces are the probes' (the CSV keeps 13 significant digits).
        assert!((row.top_force / top[i] - 1.0).abs() < 1e-11);
        assert!((row.bottom_force / bottom[i] - 1.0).abs() < 1e-11);
        // Every centroid z is free: the z-forces on the filament sum to the residual's z
        // components, |Σ r_z| ≤ √n ‖r‖ (Cauchy–Schwarz), and ‖r‖ met the force tolerance.
        // (The stabilisation's drag is the rest of the residual: below 10⁻³ of the reactions
        // at rest.)
        assert!(
            (row.top_force + row.bottom_force).abs() <= n_nodes.sqrt() * (rec.residual + rec.drag),
            "planes out of balance: {} + {} (residual {}, drag {})",
            row.top_force,
            row.bottom_force,
            rec.residual,
            rec.drag
        );
        assert!(
            rec.drag <= 1e-3 * rec.reference,
            "step {} not at rest",
            rec.step
        );
        assert!(
            row.top_force > previous,
            "the force must grow with the compression"
        );
        previous = row.top_force;
        assert!((row.gap - (h0 - closure * rec.lambda)).abs() < 1e-12);
        assert!((row.compaction - closure * rec.lambda / h0).abs() < 1e-12);
        assert!(
            (row.pressure - 0.5 * (row.top_force - row.bottom_force) / area).abs()
                < 1e-9 * row.pressure
        );
        let vf = PI * radius * radius * len / (area * row.thickness);
        assert!((row.fibre_volume_fraction / vf - 1.0).abs() < 1e-12);
        // The section's extreme heights lie within the planes' penetration of the gap.
        assert!(
            row.thickness > row.gap
                && row.thickness - row.gap < 2.0 * row.max_penetration * radius + 1e-12
        );
    }
    for f in ["compression.svg", "compression.png"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    let svg = std::fs::read_to_string(dir.join("compression.svg")).unwrap();
    assert!(svg.contains("pressure against thickness") && svg.contains("fibre volume fraction"));
}

fn write_scenario(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The quick start with another load case and its run to start from.
fn quickstart_with(start: &str, load: &str, topology_from: &str, topology_to: &str) -> String {
    let text = std::fs::read_to_string(root().join("scenarios/quickstart.ron")).unwrap();
    assert!(text.contains(topology_from));
    let i = text.find("load: InitialConfiguration").unwrap();
    let j = i + text[i..].find('\n').unwrap();
    let mut s = format!("{}{load}{}", &text[..i], &text[j..]);
    s = s.replace(topology_from, topology_to);
    s.replacen(
        "units: (length: \"mm\", force: \"N\"),",
        &format!("units: (length: \"mm\", force: \"N\"),\n    start_from: {start},"),
        1,
    )
}

/// A scenario whose start run is missing says which run to make first, as the command to type.
#[test]
fn a_missing_start_run_names_the_command_to_type() {
    let dir = out_dir("compression_missing_start");
    let qs = root().join("scenarios/quickstart.ron");
    let start = format!(
        "(run: \"nowhere/quickstart\", scenario: \"{}\")",
        qs.display()
    );
    let text = quickstart_with(
        &start,
        "load: Ramp(increments: 1, name: \"hold\"),",
        "element_length",
        "element_length",
    );
    let p = write_scenario(&dir, "s.ron", &text);
    let err = tela::run_file(&p, &dir.join("out"), &RunOptions::default())
        .err()
        .expect("refused")
        .to_string();
    let want = format!(
        "no finished run there; run it first: tela run {} --out {}",
        qs.display(),
        dir.join("nowhere/quickstart").display()
    );
    assert!(err.contains(&want), "{err}");
    assert!(!dir.join("out/summary.json").exists(), "nothing run");
}

/// A scenario whose topology is not the start run's is refused, naming the parameter.
#[test]
fn a_start_run_of_another_topology_is_refused_naming_what_differs() {
    let dir = out_dir("compression_other_topology");
    let qs = root().join("scenarios/quickstart.ron");
    let start = format!("(run: \"nowhere\", scenario: \"{}\")", qs.display());
    let text = quickstart_with(
        &start,
        "load: Ramp(increments: 1, name: \"hold\"),",
        "filaments_per_yarn: 1",
        "filaments_per_yarn: 7",
    );
    let p = write_scenario(&dir, "s.ron", &text);
    let loaded = tela::core::scenario::load(&p).unwrap();
    let err = match loaded.scenario.prepare() {
        Err(e) => e.in_scenario(&p, &loaded.text).to_string(),
        Ok(_) => panic!("accepted another topology"),
    };
    assert!(
        err.contains("topology")
            && err.contains("filaments_per_yarn")
            && err.contains("7 here, 1 there"),
        "{err}"
    );
    assert!(err.contains("s.ron:"), "names the file and line: {err}");
}

/// Starting from the finished quick start with the same conditions and the contact it ends
/// with, and a load case that adds nothing: the run starts in the quick start's state (its
/// conditions' history restored, its stages done) and settles near it. The quick start ends
/// with a stabilisation drag (`final_stabilisation_force`), so its last state is not exactly
/// at rest and the settling moves it by a fraction of a radius (0.17 r today); from the
/// reference (superimposed yarns) the same run would have to move the yarns by several radii.
#[test]
fn a_run_started_from_the_quick_start_continues_from_its_state() {
    let dir = out_dir("compression_from_quickstart");
    let start_dir = dir.join("quickstart");
    let qs = root().join("scenarios/quickstart.ron");
    let first = tela::run_file(&qs, &start_dir, &RunOptions::default()).unwrap();
    assert!(first.converged());
    let start = format!("(run: \"quickstart\", scenario: \"{}\")", qs.display());
    let text = quickstart_with(
        &start,
        "load: Ramp(increments: 2, name: \"hold\"),",
        "element_length",
        "element_length",
    );
    // The contact the quick start ends with: standard normals, no gap reduction, its law at
    // the regularisation width its relaxation narrows to (0.5 × 0.02); and the stabilisation
    // its relaxation fades to (10⁻⁶), which holds the yarns resting at zero gap.
    let i = text.find("contact: (").unwrap();
    let j = i + text[i..].find("\n    ),").unwrap() + "\n    ),".len();
    let text = format!(
        "{}contact: (law: PenaltyCoulomb(penalty: Relative(2e-2), regularisation: 0.01)),\n    solver: Newton(stabilisation: 1e-6),{}",
        &text[..i],
        &text[j..]
    );
    let p = write_scenario(&dir, "hold.ron", &text);
    let r = tela::run_file(&p, &dir.join("hold"), &RunOptions::default()).unwrap();
    assert!(r.converged(), "{:?}", r.summary.message);
    let s = r
        .summary
        .started_from
        .as_ref()
        .expect("started_from in the summary");
    assert_eq!(s.conditions_restored, vec![0]);
    assert_eq!(s.step, first.records.len());
    assert_eq!(r.records[0].stage_name, "hold");
    assert_eq!(r.records[0].step, 1);
    let radius = r.model.filaments[0].section.radius;
    let moved = (0..r.model.n_filament_nodes())
        .map(|n| (r.model.position(&r.q, n) - first.model.position(&first.q, n)).norm())
        .fold(0.0, f64::max);
    println!(
        "largest move from the start state: {:.3e} r",
        moved / radius
    );
    let from_reference = (0..r.model.n_filament_nodes())
        .map(|n| {
            (r.model.position(&r.model.reference, n) - first.model.position(&first.q, n)).norm()
        })
        .fold(0.0, f64::max);
    println!(
        "the start state is {:.3} r from the reference",
        from_reference / radius
    );
    assert!(from_reference > 3.0 * radius);
    assert!(moved < 0.25 * radius, "moved {moved} from the start state");
}

/// The finished quick start the compression runs start from: one run for the whole binary.
fn shared_quickstart() -> &'static Path {
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = out_dir("compression_shared_quickstart");
        let qs = root().join("scenarios/quickstart.ron");
        let r = tela::run_file(&qs, &dir, &RunOptions::default()).unwrap();
        assert!(r.converged(), "{:?}", r.summary.message);
        dir
    })
}

/// `scenarios/quickstart_compression.ron` from the shared quick start, after substitutions.
fn compression_from_quickstart(
    tag: &str,
    subs: &[(&str, &str)],
) -> (
    tela::core::run::RunResult,
    Vec<tela::plugins::load::transverse_compression::CurveRow>,
) {
    let qs = root().join("scenarios/quickstart.ron");
    let mut text =
        std::fs::read_to_string(root().join("scenarios/quickstart_compression.ron")).unwrap();
    let start = "start_from: (run: \"../out/quickstart\", scenario: \"quickstart.ron\")";
    assert!(text.contains(start));
    text = text.replace(
        start,
        &format!(
            "start_from: (run: \"{}\", scenario: \"{}\")",
            shared_quickstart().display(),
            qs.display()
        ),
    );
    for (a, b) in subs {
        assert!(text.contains(a), "no {a:?}");
        text = text.replace(a, b);
    }
    let dir = out_dir(&format!("compression_{tag}"));
    let p = write_scenario(&dir, "s.ron", &text);
    let out = dir.join("out");
    let r = tela::run_file(&p, &out, &RunOptions::default()).unwrap();
    assert!(r.converged(), "{tag}: {:?}", r.summary.message);
    let curve = read_curve(&out.join("compression.csv")).unwrap();
    (r, curve)
}

/// The pressure at `compaction`, linear between the curve's rows (0 before the first).
fn pressure_at(curve: &[tela::plugins::load::transverse_compression::CurveRow], c: f64) -> f64 {
    let mut before = (0.0, 0.0);
    for row in curve {
        if row.compaction >= c {
            let (c0, p0) = before;
            return p0 + (row.pressure - p0) * (c - c0) / (row.compaction - c0).max(1e-300);
        }
        before = (row.compaction, row.pressure);
    }
    before.1
}

/// Regression (issue 12): the quick start's cell compressed to half its thickness stopped at
/// 35 % of its closure (λ = 0.350, twelve cut-backs). Its increments converged with
/// penetrations of 0.2–0.4 r that their elements did not see: a crossing is a point contact,
/// the elements keep their material sections over the increment, and the yarns squeezed
/// sideways slide along the yarns they cross, so that the crossing point moved between two
/// elements spaced one radius apart; the next detection found those penetrations with forces
/// a hundred times the cell's, whatever the increment. With the crossings sampled for loading
/// (`Stage::crossing_sampling`) and the yarns free to misalign in their columns (five weft
/// yarns of one column are 5 × 2 r_M = 53 % of the cell's thickness: held in line by the quick
/// start's holding, they cannot fit into half of it), the cell reaches half its thickness and
/// settles at rest: the planes balance, the fibre volume fraction rises, the penetrations stay
/// below 2 % r_M. With the load case's defaults (no solver option) every step is an
/// equilibrium: its drag within 2·10⁻³ of the reactions (`rest`; 18 of the 20 loading steps
/// below 10⁻³), the curve's forces the fabric's.
/// Its yarns, one solid macro-filament each and frictionless, slide across rather than
/// compact: the pressure is not monotonic (stacks give way sideways, 22.5–35 %), but it
/// stiffens towards the end — the slope over the last quarter of the compaction many times
/// the first quarter's (33× today) — as the yarns jam.
#[test]
fn regression_issue_12_quick_start_cell_compresses_to_half_its_thickness() {
    let (r, curve) = compression_from_quickstart("half", &[]);
    check_curve(&r, &curve, 0.02, true);
    check_half_thickness_at_rest(&r, &curve, 1e-3);
    // The release's first increment may end short of rest (its start is the quick start's
    // holding's equilibrium, not this one's: 3.3·10⁻³); the second and every loading step at
    // rest or within a few 10⁻⁴ of it.
    for rec in &r.records[1..] {
        println!(
            "step {} ({}): drag {:.2e} of the reactions",
            rec.step,
            rec.stage_name,
            rec.drag / rec.reference
        );
        // The passes stop at 10⁻³ or when they no longer converge: 1.4·10⁻³ at most today,
        // at the first loading steps, whose reactions are small.
        assert!(
            rec.drag <= 2e-3 * rec.reference,
            "step {} not at rest",
            rec.step
        );
    }
    let last = curve.last().unwrap();
    assert!(last.pressure > 3.0 * curve[0].pressure && last.fibre_volume_fraction > 0.11);
    let end = last.compaction;
    let first = pressure_at(&curve, end / 4.0) / (end / 4.0);
    let final_quarter = (last.pressure - pressure_at(&curve, 0.75 * end)) / (end / 4.0);
    println!("slopes: first quarter {first:.3e}, last quarter {final_quarter:.3e}");
    assert!(
        final_quarter > 10.0 * first,
        "{final_quarter} against {first}"
    );
}

/// Under the quick start's own holding (each yarn's ends held in line across its column) the
/// cell's columns stand as pillars: compressed to 45 % (its five-yarn weft columns are solid at
/// 1 − 5·2 r_M/h₀ = 46.7 %), the pressure rises steeply towards that maximum compaction, as in
/// the paper's Figure 11 — the slope over the last quarter of the compaction many times the
/// first quarter's —, every step an equilibrium (no stabilisation) with the planes balanced.
/// Not monotonic: binders pressed between the columns give way (single steps where the
/// pressure peaks and falls back), and there the penetrations reach 2.9 % r_M and the sections'
/// extent (the thickness) grows by a step while the planes close.
#[test]
fn quick_start_holding_stiffens_towards_its_maximum_compaction() {
    let (r, curve) = compression_from_quickstart(
        "held_in_line",
        &[
            (
                "HierarchicalHolding(column: [\n        Averaged(level: Column, directions: [Normal]),\n        Averaged(level: Column, directions: [Transverse]),\n        Periodic(level: Yarn, directions: [Transverse, Normal]),\n    ], layer: [",
                "HierarchicalHolding(layer: [",
            ),
            (
                "TransverseCompression(final_thickness: 0.5, increments: 20)",
                "TransverseCompression(final_thickness: 0.55, increments: 20, stabilisation: (0, 0), release: 0)",
            ),
        ],
    );
    check_curve(&r, &curve, 0.035, false);
    assert!(curve.iter().all(|row| row.drag == 0.0));
    let (first, end) = (&curve[0], curve.last().unwrap());
    assert!(
        end.thickness < 0.6 * first.thickness
            && end.fibre_volume_fraction > 1.6 * first.fibre_volume_fraction
    );
    let last = curve.last().unwrap();
    let end = last.compaction;
    assert!((end - 0.45).abs() < 1e-12);
    let first = pressure_at(&curve, end / 4.0) / (end / 4.0);
    let final_quarter = (last.pressure - pressure_at(&curve, 0.75 * end)) / (end / 4.0);
    println!("slopes: first quarter {first:.3e}, last quarter {final_quarter:.3e}");
    assert!(
        final_quarter > 10.0 * first,
        "{final_quarter} against {first}"
    );
    assert!(last.pressure > 100.0 * curve[0].pressure);
}

/// A run started from another whose `HierarchicalHolding` is written differently keeps the
/// history of the parts written alike (`BoundaryCondition::part_fragments`). Written part by
/// part as the quick start's defaults are, every part's multipliers come from the quick start
/// and the run is the one that starts from the identical condition, to round-off; with the
/// layers' bodies freed along their normal, every other part keeps its multipliers. Started
/// afresh, the ties' multipliers — the filaments' internal forces across the cell's faces —
/// would leave the start out of balance (the 2 × 2 × 7 cell's by 2.3·10³ N, its reactions
/// 0.5 N).
#[test]
fn a_holding_changed_in_one_part_keeps_the_other_parts_history() {
    let dir = out_dir("compression_parts_restored");
    let qs = root().join("scenarios/quickstart.ron");
    let start = format!(
        "(run: \"{}\", scenario: \"{}\")",
        shared_quickstart().display(),
        qs.display()
    );
    let layer = |normal: &str| {
        format!(
            "HierarchicalHolding(layer: [
        Averaged(level: Layer, directions: [Normal]),
        Averaged(level: Layer, directions: [Transverse], each: true),
        Periodic(level: Column, directions: [Transverse, Normal]),
        BodyConditions(level: Layer, fixed: [Transverse, {normal}Longitudinal]),
        BodyConditions(level: Column, fixed: [Longitudinal]),
    ])"
        )
    };
    let hold = |tag: &str, holding: &str| {
        let text = quickstart_with(
            &start,
            "load: Ramp(increments: 1, name: \"hold\"),",
            "element_length",
            "element_length",
        )
        .replace("HierarchicalHolding()", holding);
        let i = text.find("contact: (").unwrap();
        let j = i + text[i..].find("\n    ),").unwrap() + "\n    ),".len();
        let text = format!(
            "{}contact: (law: PenaltyCoulomb(penalty: Relative(2e-2), regularisation: 0.01)),{}",
            &text[..i],
            &text[j..]
        );
        let p = write_scenario(&dir, &format!("{tag}.ron"), &text);
        let r = tela::run_file(&p, &dir.join(tag), &RunOptions::default()).unwrap();
        assert!(r.converged(), "{tag}: {:?}", r.summary.message);
        r
    };
    let same = hold("same", "HierarchicalHolding()");
    let written = hold("written", &layer("Normal, "));
    let freed = hold("freed", &layer(""));
    let from = |r: &tela::core::run::RunResult| r.summary.started_from.clone().unwrap();
    assert_eq!(from(&same).conditions_restored, vec![0]);
    assert!(from(&written).conditions_restored.is_empty());
    assert_eq!(
        from(&written).condition_parts_restored,
        vec![(0, (0..16).collect::<Vec<_>>())]
    );
    let mut kept: Vec<usize> = (0..16).collect();
    kept.retain(|&k| k != 11);
    assert_eq!(from(&freed).condition_parts_restored, vec![(0, kept)]);
    let radius = same.model.filaments[0].section.radius;
    let apart = (0..same.model.n_filament_nodes())
        .map(|n| (same.model.position(&same.q, n) - written.model.position(&written.q, n)).norm())
        .fold(0.0, f64::max);
    println!(
        "the same holding written part by part ends {:.3e} r from it",
        apart / radius
    );
    assert!(apart < 1e-9 * radius);
}
