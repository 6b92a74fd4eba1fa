//! `tela bench`: the timings behind docs/PERFORMANCE.md.

use clap::Subcommand;
use serde::Serialize;
use std::time::Instant;
use tela::core::solver::assembly::{DofMap, System};

#[derive(Subcommand, Clone)]
pub enum Which {
    /// Contact detection (broad phase, proximity zones, contact elements) on a fabric-like
    /// packing of yarns of 25 filaments, crossing in two layers.
    Contact {
        /// Numbers of filaments.
        #[arg(long, value_delimiter = ',', default_value = "64,400,1600")]
        filaments: Vec<usize>,
        /// Elements per filament.
        #[arg(long, default_value_t = 80)]
        elements: usize,
        /// Yarns per direction in each layer; larger samples then stack layers at a fixed
        /// filament length (default: a single layer pair growing in extent).
        #[arg(long)]
        yarns_per_layer: Option<usize>,
    },
    /// The solver tiers of docs/PERFORMANCE.md, whole runs each in its own process (so that
    /// its peak memory is its own): S the plain weave with 7 macro-filaments per yarn, M the
    /// 8 × 8 interlock cell with 1, L the same with 7, XL the paper's case (25 per yarn).
    Tiers {
        /// Tiers to run.
        #[arg(long, value_delimiter = ',', default_value = "S,M,L")]
        tiers: Vec<String>,
        /// Thread counts to run each tier with.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Directory for the runs' outputs (one subdirectory per tier and thread count).
        #[arg(long, default_value = "out/tiers")]
        out: std::path::PathBuf,
        /// Stop each run after this many converged increments (a partial measurement).
        #[arg(long)]
        max_steps: Option<usize>,
    },
    /// One Newton iteration of the initial configuration's first separation increment — the
    /// superimposed start, the most contact there is — on the 7-macro-filament cell's
    /// scenario with the topology resized: detection, assembly (beams, conditions, contact
    /// within filaments), the preconditioner's analysis and factorisation, one Krylov solve
    /// to 10⁻³, and the contact operator's product alone.
    Scaling {
        /// Weft and warp columns (8: the paper's cell; 16: its 2 × 2 tiling).
        #[arg(long, default_value_t = 8)]
        columns: usize,
        /// Macro-filaments per yarn.
        #[arg(long, default_value_t = 25)]
        per_yarn: usize,
        /// Target element length [mm] (0.25: the paper's case).
        #[arg(long, default_value_t = 0.25)]
        element_length: f64,
    },
    /// One Newton iteration (assembly + symbolic analysis + factorisation + solve) on straight
    /// clamped filaments laid on a square grid, loaded by a transverse end force.
    Newton {
        /// Numbers of filaments.
        #[arg(long, value_delimiter = ',', default_value = "64,400,1600")]
        filaments: Vec<usize>,
        /// Elements per filament.
        #[arg(long, default_value_t = 80)]
        elements: usize,
    },
}

#[derive(Serialize)]
struct ContactBench {
    filaments: usize,
    yarns_per_layer: Option<usize>,
    yarns: usize,
    elements_per_filament: usize,
    threads: usize,
    segments: usize,
    contact_elements: usize,
    detection_s: f64,
}

/// A fabric-like packing: yarns of 25 macro-filaments (5 × 5, hexagonally staggered, touching),
/// half along x in the lower layer, half along y in the upper one, so that filaments of a yarn
/// are in quasi-parallel contact and the two layers cross.
/// With `per_layer = Some(k)`, each layer holds k yarns per direction and larger samples stack
/// more layers (the filament length stays fixed); otherwise one layer pair grows in extent.
pub fn fabric_scenario(n: usize, elements: usize, per_layer: Option<usize>) -> String {
    let r = 0.1095f64;
    let yarns = n.div_ceil(25);
    let per_dir = per_layer.unwrap_or(yarns.div_ceil(2));
    let width = 10.0 * r + 0.2;
    let length = per_dir as f64 * width;
    let height = 5.0 * r * 3f64.sqrt() + 2.0 * r * (1.0 - 3f64.sqrt() / 2.0);
    let mut fils = String::new();
    for k in 0..n {
        let (yarn, f) = (k / 25, k % 25);
        let (row, col) = ((f / 5) as f64, (f % 5) as f64);
        // Hexagonal staggering: odd rows shifted by r, rows √3 r apart.
        let u = col * 2.0 * r + if (f / 5) % 2 == 1 { r } else { 0.0 } - 4.0 * r;
        let w = r + row * 3f64.sqrt() * r;
        let slot = ((yarn / 2) % per_dir) as f64 * width + width / 2.0;
        let base = (yarn / (2 * per_dir)) as f64 * 2.0 * height;
        let (from, to) = if yarn % 2 == 0 {
            ((0.0, slot + u, base + w), (length, slot + u, base + w))
        } else {
            (
                (slot + u, 0.0, base + height + w),
                (slot + u, length, base + height + w),
            )
        };
        fils.push_str(&format!(
            "(name: \"f{k}\", from: ({}, {}, {}), to: ({}, {}, {}), elements: {elements}, radius: {r}, bundle: 1920),\n",
            from.0, from.1, from.2, to.0, to.1, to.2
        ));
    }
    format!(
        "Scenario(title: \"contact bench\", topology: Explicit(filaments: [{fils}]),
          material: StVenantKirchhoff(young: 276000, poisson: 0.3), beam: EnhancedDirectorBeam(),
          contact: (law: PenaltyCoulomb(friction: 0.2)), load: Ramp(increments: 1), outputs: [])"
    )
}

fn contact_detection(
    n: usize,
    elements: usize,
    per_layer: Option<usize>,
) -> tela::core::Result<ContactBench> {
    use tela::core::bc::LoadState;
    let text = fabric_scenario(n, elements, per_layer);
    let sc = tela::core::scenario::parse(&text, std::path::Path::new("<bench>"))?;
    let model = sc.build()?;
    let settings = sc.contact.as_ref().expect("contact settings");
    let stages = vec!["load".to_string()];
    let mut engine = tela::core::contact::ContactEngine::new(
        settings,
        sc.material.axial_modulus(),
        &model,
        &stages,
    )?;
    let ls0 = LoadState {
        stage: 0,
        stage_name: "load",
        lambda: 0.0,
    };
    let ls1 = LoadState {
        stage: 0,
        stage_name: "load",
        lambda: 1.0,
    };
    // Warm up once, then time the best of three.
    engine.detect(&model, &model.reference, &ls0, &ls1, &stages);
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        engine.detect(&model, &model.reference, &ls0, &ls1, &stages);
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(ContactBench {
        filaments: n,
        yarns_per_layer: per_layer,
        yarns: n.div_ceil(25),
        elements_per_filament: elements,
        threads: rayon::current_num_threads(),
        segments: n * elements,
        contact_elements: engine.elements.len(),
        detection_s: best,
    })
}

#[derive(Serialize)]
struct NewtonBench {
    filaments: usize,
    elements_per_filament: usize,
    threads: usize,
    dofs: usize,
    nnz: usize,
    factor_nnz: usize,
    pattern_s: f64,
    assembly_s: f64,
    analysis_s: f64,
    factorization_s: f64,
    solve_s: f64,
    iteration_s: f64,
    peak_rss_mb: f64,
}

fn peak_rss_mb() -> f64 {
    tela::core::memory::peak_mb().unwrap_or(f64::NAN)
}

/// The scenario of the benchmark: `n` filaments of length 10 mm on a square grid of pitch
/// 0.5 mm, radius 0.1095 mm (the paper's macro-filament), clamped at one end.
pub fn grid_scenario(n: usize, elements: usize) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut fils = String::new();
    let mut conds = String::new();
    for i in 0..n {
        let (y, z) = ((i % side) as f64 * 0.5, (i / side) as f64 * 0.5);
        fils.push_str(&format!(
            "(name: \"f{i}\", from: (0, {y}, {z}), to: (10, {y}, {z}), elements: {elements}, radius: 0.1095, bundle: 1920),\n"
        ));
        conds.push_str(&format!(
            "Clamp(node: (filament: \"f{i}\", at: Start)), Force(node: (filament: \"f{i}\", at: End), force: (0, 0, -1e-4)),\n"
        ));
    }
    format!(
        "Scenario(title: \"bench\", topology: Explicit(filaments: [{fils}]),
          material: StVenantKirchhoff(young: 276000, poisson: 0.3), beam: EnhancedDirectorBeam(),
          conditions: [{conds}], load: Ramp(increments: 1), outputs: [])"
    )
}

pub fn run(which: Which) -> Result<(), String> {
    match which {
        Which::Contact {
            filaments,
            elements,
            yarns_per_layer,
        } => {
            for n in filaments {
                let r =
                    contact_detection(n, elements, yarns_per_layer).map_err(|e| e.to_string())?;
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            }
            Ok(())
        }
        Which::Scaling {
            columns,
            per_yarn,
            element_length,
        } => {
            let r = scaling(columns, per_yarn, element_length).map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            Ok(())
        }
        Which::Tiers {
            tiers,
            threads,
            out,
            max_steps,
        } => run_tiers(&tiers, &threads, &out, max_steps),
        Which::Newton {
            filaments,
            elements,
        } => {
            for n in filaments {
                let r = newton_iteration(n, elements).map_err(|e| e.to_string())?;
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            }
            Ok(())
        }
    }
}

fn newton_iteration(n: usize, elements: usize) -> tela::core::Result<NewtonBench> {
    use tela::core::bc::{BcContext, LoadState};
    let text = grid_scenario(n, elements);
    let sc = tela::core::scenario::parse(&text, std::path::Path::new("<bench>"))?;
    let model = sc.build()?;
    let stages = vec!["load".to_string()];
    let cx = BcContext {
        model: &model,
        stages: &stages,
    };
    let ls = LoadState {
        stage: 0,
        stage_name: "load",
        lambda: 1.0,
    };
    let mut pres = Vec::new();
    for c in &sc.conditions {
        c.prescribed(&cx, &ls, &mut pres);
    }
    let dofs: Vec<usize> = pres.iter().map(|p| p.0).collect();
    let t = Instant::now();
    let mut system = System::new(&model, DofMap::new(model.n_dofs(), &dofs), &[]);
    let pattern_s = t.elapsed().as_secs_f64();
    let q = model.reference.clone();
    let mut r = vec![0.0; model.n_dofs()];
    let mut f = vec![0.0; model.n_dofs()];
    let t = Instant::now();
    system.assemble(&model, &q, &mut r, true);
    for c in &sc.conditions {
        c.loads(&cx, &ls, &q, &mut f, None);
    }
    let assembly_s = t.elapsed().as_secs_f64();
    let mut rhs: Vec<f64> = system.dofs.free.iter().map(|&d| f[d] - r[d]).collect();
    let mut solver = sc.solver.linear.instantiate();
    let err = |e: tela::core::linear::LinearError| tela::core::Error::Other(e.to_string());
    let t = Instant::now();
    solver.analyse(&system.k, true).map_err(err)?;
    let analysis_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    solver.factorize(&system.k).map_err(err)?;
    let factorization_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    solver.solve(&mut rhs).map_err(err)?;
    let solve_s = t.elapsed().as_secs_f64();
    Ok(NewtonBench {
        filaments: n,
        elements_per_filament: elements,
        threads: rayon::current_num_threads(),
        dofs: system.dofs.n_free(),
        nnz: system.k.nnz(),
        factor_nnz: solver.stats().factor_nnz,
        pattern_s,
        assembly_s,
        analysis_s,
        factorization_s,
        solve_s,
        iteration_s: assembly_s + factorization_s + solve_s,
        peak_rss_mb: peak_rss_mb(),
    })
}

/// The scenario of each tier, relative to the repository.
const TIERS: [(&str, &str); 5] = [
    ("S", "scenarios/tiers/plain_weave_7.ron"),
    ("M", "scenarios/paper/angle_interlock_1.ron"),
    ("L", "scenarios/tiers/angle_interlock_8x8x7.ron"),
    ("XL", "scenarios/paper/angle_interlock_initial.ron"),
    // The paper's case without its twist stage, stabilised: what runs furthest today.
    (
        "XL-no-twist",
        "scenarios/tiers/angle_interlock_xl_no_twist.ron",
    ),
];

#[derive(Serialize)]
struct TierRow {
    tier: String,
    threads: usize,
    status: String,
    filaments: u64,
    free_dofs: u64,
    steps: u64,
    newton_iterations: u64,
    krylov_iterations: u64,
    wall_s: f64,
    peak_memory_mb: f64,
    detection_s: f64,
    assembly_s: f64,
    preconditioner_s: f64,
    krylov_s: f64,
    analysis_s: f64,
    /// Wall time not in the above: outputs, checkpoints, set-up.
    other_s: f64,
    max_contact_elements: u64,
}

fn run_tiers(
    tiers: &[String],
    threads: &[usize],
    out: &std::path::Path,
    max_steps: Option<usize>,
) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    println!("| tier | threads | status | filaments | free DOFs | steps | Newton it. | Krylov it. | wall [s] | peak [MB] | detection | assembly | preconditioner | Krylov | analysis | other | contact elements (max) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for tier in tiers {
        let Some((_, scenario)) = TIERS.iter().find(|t| t.0.eq_ignore_ascii_case(tier)) else {
            return Err(format!(
                "unknown tier '{tier}', known: {:?}",
                TIERS.map(|t| t.0)
            ));
        };
        for &t in threads {
            let dir = out.join(format!("{}_{t}", tier.to_uppercase()));
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            let mut cmd = std::process::Command::new(&exe);
            cmd.arg("--threads")
                .arg(t.to_string())
                .arg("run")
                .arg(root.join(scenario))
                .arg("--out")
                .arg(&dir);
            if let Some(m) = max_steps {
                cmd.arg("--max-steps").arg(m.to_string());
            }
            let log = std::fs::File::create(out.join(format!("{}_{t}.log", tier.to_uppercase())))
                .map_err(|e| e.to_string())?;
            let status = cmd
                .stdout(log.try_clone().map_err(|e| e.to_string())?)
                .stderr(log)
                .status()
                .map_err(|e| e.to_string())?;
            let text = std::fs::read_to_string(dir.join("summary.json"))
                .map_err(|e| format!("tier {tier}: no summary.json ({e}); exit {status}"))?;
            let s: serde_json::Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
            let f = |k: &str| s[k].as_f64().unwrap_or(0.0);
            let u = |k: &str| s[k].as_u64().unwrap_or(0);
            let tm = |k: &str| s["timings_s"][k].as_f64().unwrap_or(0.0);
            let contact = s["contact"].as_array().cloned().unwrap_or_default();
            let detection: f64 = contact
                .iter()
                .filter_map(|c| c["detection_s"].as_f64())
                .sum();
            let max_elements = contact
                .iter()
                .filter_map(|c| c["elements"].as_u64())
                .max()
                .unwrap_or(0);
            let accounted =
                detection + tm("assembly") + tm("factorization") + tm("solve") + tm("analysis");
            let row = TierRow {
                tier: tier.to_uppercase(),
                threads: t,
                status: s["status"].as_str().unwrap_or("?").to_string(),
                filaments: u("filaments"),
                free_dofs: u("free_dofs"),
                steps: u("steps"),
                newton_iterations: u("newton_iterations"),
                krylov_iterations: s["timings_s"]["krylov_iterations"].as_u64().unwrap_or(0),
                wall_s: f("wall_time_s"),
                peak_memory_mb: f("peak_memory_mb"),
                detection_s: detection,
                assembly_s: tm("assembly"),
                preconditioner_s: tm("factorization"),
                krylov_s: tm("solve"),
                analysis_s: tm("analysis"),
                other_s: (f("wall_time_s") - accounted).max(0.0),
                max_contact_elements: max_elements,
            };
            println!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} | {} |",
                row.tier,
                row.threads,
                row.status,
                row.filaments,
                row.free_dofs,
                row.steps,
                row.newton_iterations,
                row.krylov_iterations,
                row.wall_s,
                row.peak_memory_mb,
                row.detection_s,
                row.assembly_s,
                row.preconditioner_s,
                row.krylov_s,
                row.analysis_s,
                row.other_s,
                row.max_contact_elements
            );
            let json = serde_json::to_string(&row).map_err(|e| e.to_string())?;
            std::fs::write(dir.join("tier.json"), json).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct ScalingRow {
    columns: usize,
    per_yarn: usize,
    filaments: usize,
    threads: usize,
    free_dofs: usize,
    contact_elements: usize,
    detection_s: f64,
    assembly_s: f64,
    /// The part of `assembly_s` that is the contact's (its evaluation, forces and
    /// within-filament blocks).
    contact_assembly_s: f64,
    analysis_s: f64,
    factorization_s: f64,
    krylov_iterations: usize,
    solve_s: f64,
    product_s: f64,
    iteration_s: f64,
    peak_rss_mb: f64,
}

fn scaling(columns: usize, per_yarn: usize, element_length: f64) -> tela::core::Result<ScalingRow> {
    use tela::core::bc::{BcContext, LoadState};
    use tela::core::linear::Operator;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("scenarios/paper/angle_interlock_cell_7.ron");
    let text =
        std::fs::read_to_string(&path).map_err(|e| tela::core::Error::Other(e.to_string()))?;
    let text = text.replace(
        "AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 7, element_length: 0.5)",
        &format!("AngleInterlock(weft_columns: {columns}, warp_columns: {columns}, filaments_per_yarn: {per_yarn}, element_length: {element_length})"),
    );
    let sc = tela::core::scenario::parse(&text, &path)?;
    let model = sc.build()?;
    let stages = sc.load.stages();
    let names: Vec<String> = stages.iter().map(|s| s.name.clone()).collect();
    let stage = &stages[0];
    let cx = BcContext {
        model: &model,
        stages: &names,
    };
    let ls0 = LoadState {
        stage: 0,
        stage_name: &names[0],
        lambda: 0.0,
    };
    let dl = 1.0 / stage.increments.max(1) as f64;
    let ls = LoadState { lambda: dl, ..ls0 };
    let mut pres = Vec::new();
    for c in &sc.conditions {
        c.prescribed(&cx, &ls0, &mut pres);
    }
    let fixed: Vec<usize> = pres.iter().map(|p| p.0).collect();
    let extra: Vec<[usize; 2]> = sc
        .conditions
        .iter()
        .flat_map(|c| c.couplings(&cx))
        .collect();
    let mut system = System::new(&model, DofMap::new(model.n_dofs(), &fixed), &extra);
    let mut q = model.reference.clone();
    for (d, v) in &pres {
        q[*d] = *v;
    }
    for c in &sc.conditions {
        c.commit(&cx, &ls0, &q);
    }
    let settings = sc.contact.as_ref().expect("contact settings");
    let mut engine = tela::core::contact::ContactEngine::new(
        settings,
        sc.material.axial_modulus(),
        &model,
        &names,
    )?;
    engine.set_stage_contact(stage.contact);
    engine.penalty_factor = stage.penalty_at(dl);
    engine.regularisation_factor = stage.regularisation_at(dl);
    let t = Instant::now();
    engine.detect(&model, &q, &ls0, &ls, &names);
    let detection_s = t.elapsed().as_secs_f64();
    // The assembly three times over (each from zero: `assemble` clears the residual and the
    // values), its best time kept: the first touches the fresh pattern's pages.
    let mut r = vec![0.0; model.n_dofs()];
    let mut f = vec![0.0; model.n_dofs()];
    let (mut assembly_s, mut contact_assembly_s) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        f.iter_mut().for_each(|v| *v = 0.0);
        let t = Instant::now();
        system.assemble(&model, &q, &mut r, true);
        {
            let mut sink = system.sink();
            for c in &sc.conditions {
                c.loads(&cx, &ls, &q, &mut f, Some(&mut sink));
            }
        }
        let tc = Instant::now();
        system.add_contact_within(&model, &mut engine, &q, &mut r, true);
        contact_assembly_s = contact_assembly_s.min(tc.elapsed().as_secs_f64());
        assembly_s = assembly_s.min(t.elapsed().as_secs_f64());
    }
    let mut rhs: Vec<f64> = system.dofs.free.iter().map(|&d| f[d] - r[d]).collect();
    let err = |e: tela::core::linear::LinearError| tela::core::Error::Other(e.to_string());
    use tela::core::linear::LinearSolver;
    let mut solver = tela::core::linear::Krylov::default().instantiate();
    let t = Instant::now();
    solver.analyse(&system.k, engine.symmetric()).map_err(err)?;
    let analysis_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    solver.factorize(&system.k).map_err(err)?;
    let factorization_s = t.elapsed().as_secs_f64();
    let free = system.dofs.filament_ranges(&model);
    let global: Vec<_> = (0..model.filaments.len())
        .map(|f| model.dof_range(f))
        .collect();
    let op = engine.cross_coupling(&system.dofs.free_of, &system.dofs.free, &free, &global);
    let t = Instant::now();
    let rep = solver.solve_with(Some(&op), &mut rhs, 1e-3).map_err(err)?;
    let solve_s = t.elapsed().as_secs_f64();
    let mut y = vec![0.0; rhs.len()];
    let t = Instant::now();
    for _ in 0..5 {
        op.apply(&rhs, &mut y);
    }
    let product_s = t.elapsed().as_secs_f64() / 5.0;
    Ok(ScalingRow {
        columns,
        per_yarn,
        filaments: model.filaments.len(),
        threads: rayon::current_num_threads(),
        free_dofs: system.dofs.n_free(),
        contact_elements: engine.elements.len(),
        detection_s,
        assembly_s,
        contact_assembly_s,
        analysis_s,
        factorization_s,
        krylov_iterations: rep.iterations,
        solve_s,
        product_s,
        iteration_s: assembly_s + factorization_s + solve_s,
        peak_rss_mb: peak_rss_mb(),
    })
}
