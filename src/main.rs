//! The `tela` command line: run, post-process, check, list plugins, benchmark.
//!
//! Exit codes (the README lists them): 0 success; 1 invalid input (a scenario or checkpoint
//! that cannot be read or does not fit, a model too large for the machine) or a file that
//! cannot be written; 2 command-line usage; 3 the solve failed; 4 stopped by a signal (Ctrl-C,
//! SIGTERM, SIGHUP), the last converged step kept; 5 stopped by `--max-steps`; 6 the output
//! directory is in use by another run or holds another run's results; 130 a second Ctrl-C
//! (aborted at once).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

mod bench;

#[derive(Parser)]
#[command(
    name = "tela",
    version,
    about = "Yarn- and fibre-scale FE simulation of fibrous materials"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

/// Plugin libraries to load before anything is read.
#[derive(Args)]
struct Libraries {
    /// Load the plugins of this shared library (a `cdylib` crate ending with
    /// `tela_core::export_plugins!`, built with the same rustc and tela-core); repeatable.
    #[arg(long = "plugin", value_name = "PATH")]
    plugin: Vec<PathBuf>,
}

/// Plugin libraries, and whether the scenario may load its own.
#[derive(Args)]
struct ScenarioLibraries {
    #[command(flatten)]
    libraries: Libraries,
    /// Load the libraries the scenario's `plugins: [...]` list names (relative to the
    /// scenario file). A library runs its code when loaded: allow it for scenarios you trust.
    #[arg(long)]
    allow_scenario_plugins: bool,
}

/// `tela run`'s arguments.
#[derive(Args)]
struct RunArgs {
    file: PathBuf,
    /// Output directory (created if needed).
    #[arg(long, short, default_value = "out")]
    out: PathBuf,
    /// No progress bar or Newton log.
    #[arg(long, short)]
    quiet: bool,
    /// Log every Newton iteration.
    #[arg(long, short)]
    verbose: bool,
    /// Continue from DIR/checkpoint.json (written at every converged step) where an
    /// earlier run stopped — interrupted, failed or limited by --max-steps — as if it had
    /// not stopped.
    #[arg(long)]
    resume: bool,
    /// Stop after this many converged increments (counting those resumed from).
    #[arg(long, value_name = "N")]
    max_steps: Option<usize>,
    /// Replace the run DIR holds: remove its files (summary, history, checkpoint, state,
    /// ParaView series, reports, pictures) before starting. Without it, a directory holding
    /// another run is refused.
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    #[command(flatten)]
    libraries: ScenarioLibraries,
}

/// `tela plugins`' arguments.
#[derive(Args)]
struct PluginsArgs {
    /// Only this kind (e.g. "beam model", "boundary condition").
    #[arg(long)]
    kind: Option<String>,
    /// Print the Markdown reference instead.
    #[arg(long)]
    markdown: bool,
    /// Print the stamp a plugin library must carry to be loaded by this tela.
    #[arg(long)]
    stamp: bool,
    #[command(flatten)]
    libraries: Libraries,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write summary.json, history.csv and a ParaView series into DIR.
    Run(RunArgs),
    /// Draw a run's pictures again from its directory: cross-sections at any cut of any step it
    /// kept (its last one, or one with a ParaView frame), and its loading curves.
    Post {
        /// The run's output directory (`tela run … --out DIR`).
        dir: PathBuf,
        /// The step to draw (default: the last converged one).
        #[arg(long, value_name = "STEP")]
        at: Option<usize>,
        /// A cut: `x=0.5` (fraction 0–1 of the sample's extent along x) or `y=1.2mm` (a
        /// position in the scenario's length unit); repeatable. Default: the scenario's
        /// CrossSections cuts, or x=0.5 and y=0.5.
        #[arg(long, value_name = "AXIS=AT")]
        cut: Vec<String>,
        /// Where to write the pictures (default: DIR/post).
        #[arg(long, short)]
        out: Option<PathBuf>,
        #[command(flatten)]
        libraries: Libraries,
    },
    /// Validate a scenario (parse, plugins, parameters, model) without solving.
    Check {
        file: PathBuf,
        #[command(flatten)]
        libraries: ScenarioLibraries,
    },
    /// List every plugin by kind with its parameters.
    Plugins(PluginsArgs),
    /// Benchmarks (see docs/PERFORMANCE.md).
    Bench {
        #[command(subcommand)]
        which: bench::Which,
    },
}

/// The exit codes of `tela` (see the module docs and the README).
mod code {
    pub const INPUT: u8 = 1;
    pub const USAGE: u8 = 2;
    pub const SOLVER: u8 = 3;
    pub const SIGNAL: u8 = 4;
    pub const MAX_STEPS: u8 = 5;
    pub const OUTPUT_DIR: u8 = 6;
}

fn error_code(e: &tela::core::Error) -> u8 {
    use tela::core::Error;
    match e {
        Error::Solver { .. } => code::SOLVER,
        Error::OutputDir { .. } => code::OUTPUT_DIR,
        _ => code::INPUT,
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tela::init();
    if let Some(n) = cli.threads {
        if let Err(code) = set_threads(n) {
            return code;
        }
    }
    match cli.command {
        Command::Run(a) => run(a),
        Command::Post {
            dir,
            at,
            cut,
            out,
            libraries,
        } => post(dir, at, cut, out, &libraries),
        Command::Check { file, libraries } => {
            if let Err(code) = load_libraries(&libraries.libraries) {
                return code;
            }
            match check(&file, libraries.allow_scenario_plugins) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(error_code(&e))
                }
            }
        }
        Command::Plugins(a) => plugins(a),
        Command::Bench { which } => match bench::run(which) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(code::INPUT)
            }
        },
    }
}

/// Sizes rayon's pool (`--threads`), capped at the machine's cores.
fn set_threads(mut n: usize) -> Result<(), ExitCode> {
    if n == 0 {
        eprintln!("error: --threads must be at least 1");
        return Err(ExitCode::from(code::USAGE));
    }
    let cores = std::thread::available_parallelism().map_or(n, |c| c.get());
    if n > cores {
        eprintln!(
            "warning: --threads {n} is more than this machine's {cores} cores; using {cores}"
        );
        n = cores;
    }
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
    {
        eprintln!("error: cannot set {n} threads: {e}");
        return Err(ExitCode::from(code::USAGE));
    }
    Ok(())
}

/// `tela run`: the run, its outcome as the exit code.
fn run(a: RunArgs) -> ExitCode {
    if let Err(code) = load_libraries(&a.libraries.libraries) {
        return code;
    }
    let flag = Arc::new(AtomicBool::new(false));
    let f2 = flag.clone();
    // SIGINT, SIGTERM and SIGHUP (the `termination` feature of ctrlc) all stop the run
    // after the current iteration.
    let _ = ctrlc::set_handler(move || {
        if f2.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the current iteration, keeping the last converged step (Ctrl-C again to abort)");
    });
    let opts = tela::core::run::RunOptions {
        progress: !a.quiet,
        interrupt: Some(flag),
        verbose: a.verbose,
        resume: a.resume,
        max_steps: a.max_steps,
        overwrite: a.overwrite,
        allow_scenario_plugins: a.libraries.allow_scenario_plugins,
    };
    match tela::run_file(&a.file, &a.out, &opts) {
        Ok(r) => {
            let s = &r.summary;
            let all = s.timings_s.newton_iterations;
            let failed = if all > s.newton_iterations {
                format!(" ({all} corrections solved, failed attempts included)")
            } else {
                String::new()
            };
            eprintln!(
                "{}: {} steps, {} Newton iterations{failed}, {:.2} s → {}",
                s.status,
                s.steps,
                s.newton_iterations,
                s.wall_time_s,
                a.out.join("summary.json").display()
            );
            let message = s.message.clone().unwrap_or_default();
            match (s.status.as_str(), s.stopped_by.as_deref()) {
                ("converged", _) => ExitCode::SUCCESS,
                ("interrupted", Some("max_steps")) => {
                    eprintln!("stopped: {message}");
                    ExitCode::from(code::MAX_STEPS)
                }
                ("interrupted", _) => {
                    eprintln!("stopped: {message}");
                    ExitCode::from(code::SIGNAL)
                }
                _ => {
                    eprintln!("error: {message}");
                    ExitCode::from(code::SOLVER)
                }
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(error_code(&e))
        }
    }
}

/// `tela post`: a run's pictures drawn again.
fn post(
    dir: PathBuf,
    at: Option<usize>,
    cut: Vec<String>,
    out: Option<PathBuf>,
    libraries: &Libraries,
) -> ExitCode {
    if let Err(code) = load_libraries(libraries) {
        return code;
    }
    let opts = tela::plugins::post::redraw::PostOptions { at, cuts: cut, out };
    match tela::plugins::post::redraw::post(&dir, &opts) {
        Ok(p) => {
            eprintln!("step {}:", p.step);
            for f in &p.files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(error_code(&e))
        }
    }
}

/// `tela plugins`: the registry, as a list or as Markdown.
fn plugins(a: PluginsArgs) -> ExitCode {
    if let Err(code) = load_libraries(&a.libraries) {
        return code;
    }
    if a.stamp {
        print!("{}", tela::core::library::stamp());
        return ExitCode::SUCCESS;
    }
    if a.markdown {
        print!("{}", tela::plugins_markdown());
        return ExitCode::SUCCESS;
    }
    let mut current = "";
    for l in tela::all_plugins() {
        if a.kind.as_deref().is_some_and(|k| k != l.kind && k != l.key) {
            continue;
        }
        if l.kind != current {
            current = l.kind;
            println!("\n{} (scenario field `{}`):", l.kind, l.key);
        }
        println!(
            "  {:<22} {}",
            l.name,
            l.summary.lines().next().unwrap_or("")
        );
        if let Some(lib) = &l.library {
            println!("      (loaded from {})", lib.display());
        }
        for p in &l.params {
            let d = p
                .default
                .as_deref()
                .map(|d| format!(" = {d}"))
                .unwrap_or_else(|| " (required)".into());
            println!(
                "      {:<24} {}{}",
                format!("{}: {}", p.name, p.ty),
                first_sentence(p.doc),
                d
            );
        }
    }
    ExitCode::SUCCESS
}

/// Loads the `--plugin` libraries; the exit code on failure.
fn load_libraries(libraries: &Libraries) -> Result<(), ExitCode> {
    tela::load_libraries(&libraries.plugin).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(error_code(&e))
    })
}

/// `tela check`: what `tela run` checks before its first increment, without solving.
fn check(file: &std::path::Path, allow_scenario_plugins: bool) -> tela::core::Result<()> {
    let l = tela::core::scenario::load_allowing(file, allow_scenario_plugins)?;
    let sc = &l.scenario;
    let p = sc.prepare().map_err(|e| e.in_scenario(file, &l.text))?;
    let names: Vec<String> = p.stages.iter().map(|s| s.name.clone()).collect();
    let stabilised = sc.solver.stabilisation > 0.0
        || p.stages
            .iter()
            .any(|s| s.stabilisation.is_some_and(|(a, b)| a > 0.0 || b > 0.0));
    let note = tela::core::solver::preflight::preflight(
        &p.model,
        &sc.conditions,
        &names,
        &sc.solver,
        sc.contact.is_some(),
        stabilised,
    )
    .map_err(|e| e.in_scenario(file, &l.text))?;
    let m = &p.model;
    println!(
        "{}: ok — '{}': {} filaments, {} nodes, {} DOFs, {} conditions, {} probes",
        file.display(),
        sc.title,
        m.filaments.len(),
        m.n_nodes(),
        m.n_dofs(),
        sc.conditions.len(),
        sc.probes.len()
    );
    println!("  size: {}", p.estimate.describe());
    if let Some(n) = note {
        println!("  {n}");
    }
    Ok(())
}

fn first_sentence(s: &str) -> &str {
    s.split_inclusive(". ").next().unwrap_or(s).trim()
}
