//! The `tela` command line: run, check, list plugins, benchmark.

use clap::{Parser, Subcommand};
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

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write summary.json, history.csv and a ParaView series into DIR.
    Run {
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
    },
    /// Validate a scenario (parse, plugins, parameters, model) without solving.
    Check { file: PathBuf },
    /// List every plugin by kind with its parameters.
    Plugins {
        /// Only this kind (e.g. "beam model", "boundary condition").
        #[arg(long)]
        kind: Option<String>,
        /// Print the Markdown reference instead.
        #[arg(long)]
        markdown: bool,
    },
    /// Benchmarks (see docs/PERFORMANCE.md).
    Bench {
        #[command(subcommand)]
        which: bench::Which,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tela::init();
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: cannot set {n} threads: {e}");
            return ExitCode::from(2);
        }
    }
    match cli.command {
        Command::Run {
            file,
            out,
            quiet,
            verbose,
            resume,
            max_steps,
        } => {
            let flag = Arc::new(AtomicBool::new(false));
            let f2 = flag.clone();
            let _ = ctrlc::set_handler(move || {
                if f2.swap(true, Ordering::SeqCst) {
                    std::process::exit(130);
                }
                eprintln!("\ninterrupt: finishing the current iteration, keeping the last converged step (Ctrl-C again to abort)");
            });
            let opts = tela::core::run::RunOptions {
                progress: !quiet,
                interrupt: Some(flag),
                verbose,
                resume,
                max_steps,
            };
            match tela::run_file(&file, &out, &opts) {
                Ok(r) => {
                    let s = &r.summary;
                    eprintln!(
                        "{}: {} steps, {} Newton iterations, {:.2} s → {}",
                        s.status,
                        s.steps,
                        s.newton_iterations,
                        s.wall_time_s,
                        out.join("summary.json").display()
                    );
                    match s.status.as_str() {
                        "converged" => ExitCode::SUCCESS,
                        _ => {
                            eprintln!("error: {}", s.message.clone().unwrap_or_default());
                            ExitCode::from(3)
                        }
                    }
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Check { file } => {
            let res = tela::core::scenario::load(&file).and_then(|l| {
                let p = l.scenario.prepare().map_err(|e| e.in_file(&file))?;
                Ok((l, p.model))
            });
            match res {
                Ok((l, m)) => {
                    println!(
                        "{}: ok — '{}': {} filaments, {} nodes, {} DOFs, {} conditions, {} probes",
                        file.display(),
                        l.scenario.title,
                        m.filaments.len(),
                        m.n_nodes(),
                        m.n_dofs(),
                        l.scenario.conditions.len(),
                        l.scenario.probes.len()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Plugins { kind, markdown } => {
            if markdown {
                print!("{}", tela::plugins_markdown());
                return ExitCode::SUCCESS;
            }
            let mut current = "";
            for l in tela::all_plugins() {
                if kind.as_deref().is_some_and(|k| k != l.kind && k != l.key) {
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
        Command::Bench { which } => match bench::run(which) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
    }
}

fn first_sentence(s: &str) -> &str {
    s.split_inclusive(". ").next().unwrap_or(s).trim()
}
