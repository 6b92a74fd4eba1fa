//! Faults (issue 14): resuming from a checkpoint that does not fit, output directories shared
//! or reused, signals, exit codes, the history file. Each case asserts the exit code, that the
//! message names what it must, and that no file of an earlier run was lost or changed.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Exit codes (README, "Exit codes").
const INPUT: i32 = 1;
const SIGNAL: i32 = 4;
const MAX_STEPS: i32 = 5;
const OUTPUT_DIR: i32 = 6;

const TIP: &str = "scenarios/verification/macro_filament_tip_force.ron";
const QUICK: &str = "scenarios/quickstart.ron";

fn files_ending(d: &Path, suffix: &str) -> Vec<PathBuf> {
    snapshot(d)
        .into_keys()
        .filter(|p| p.to_string_lossy().ends_with(suffix))
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// `rel` with substitutions, written into `dir`.
fn scenario(dir: &Path, name: &str, rel: &str, subs: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(path(rel)).unwrap();
    for (a, b) in subs {
        assert!(text.contains(a), "{rel} no longer contains {a:?}");
        text = text.replacen(a, b, 1);
    }
    std::fs::create_dir_all(dir).unwrap();
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f
}

/// The tip-force cantilever in 100 000 tiny increments (the series written once): a run that
/// lasts until it is stopped.
fn long_scenario(dir: &Path) -> PathBuf {
    scenario(
        dir,
        "long.ron",
        TIP,
        &[
            (
                "load: Ramp(increments: 10)",
                "load: Ramp(increments: 100000, max_increment: 0.00001)",
            ),
            (
                "outputs: [ParaView(every: 1)]",
                "outputs: [ParaView(every: 1000000)]",
            ),
        ],
    )
}

fn spawn_run(f: &Path, out: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_tela"))
        .args([
            "run",
            f.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for(p: &Path) {
    let t0 = Instant::now();
    while !p.exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(p.exists(), "{} never appeared", p.display());
}

fn signal(child: &std::process::Child, sig: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

// ---- 3. resume ---------------------------------------------------------------------------

/// A run stopped by `--max-steps` (exit 5), then resumed with a scenario whose mesh was edited,
/// or from a hand-edited checkpoint: refused before anything uses it, with what differs, and
/// the stopped run's files unchanged.
#[test]
fn a_checkpoint_that_does_not_fit_is_refused_before_use() {
    let dir = out_dir("faults_resume");
    let out = dir.join("out");
    let (code, _, err) = tela(&[
        "run",
        TIP,
        "-o",
        out.to_str().unwrap(),
        "-q",
        "--max-steps",
        "2",
    ]);
    assert_eq!(code, MAX_STEPS, "{err}");
    let s = summary(&out);
    assert_eq!(s["stopped_by"], "max_steps");
    let edited = scenario(&dir, "edited.ron", TIP, &[("elements: 40", "elements: 20")]);
    let before = snapshot(&out);
    let resume = |f: &Path| {
        tela(&[
            "run",
            f.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
            "--resume",
        ])
    };
    let (code, _, err) = resume(&edited);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("checkpoint.json")
            && err.contains("does not fit")
            && err.contains("369 DOFs, the model has 189"),
        "{err}"
    );
    assert!(snapshot(&out) == before, "the stopped run's files changed");
    // The same DOFs, split into other filaments.
    let split = scenario(
        &dir,
        "split.ron",
        TIP,
        &[(
            "(name: \"macro_filament\", from: (0, 0, 0), to: (10, 0, 0), elements: 40, radius: 0.1095, bundle: 1920),",
            "(name: \"macro_filament\", from: (0, 0, 0), to: (5, 0, 0), elements: 20, radius: 0.1095, bundle: 1920),\n        (name: \"rest\", from: (5, 0, 0), to: (10, 0, 0), elements: 19, radius: 0.1095, bundle: 1920),",
        )],
    );
    let (code, _, err) = resume(&split);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("written for 1 filaments, the model has 2")
            && err.contains("from filament 0 on (41 nodes then, 21 now)"),
        "{err}"
    );
    assert!(snapshot(&out) == before, "the stopped run's files changed");
    // Hand-edited checkpoints.
    let original = std::fs::read_to_string(out.join("checkpoint.json")).unwrap();
    let edits: &[(&str, fn(&mut serde_json::Value), &[&str])] = &[
        (
            "step 0",
            |c| c["state"]["step"] = 0.into(),
            &["not a valid checkpoint", "increment 0"],
        ),
        (
            "λ > 1",
            |c| c["state"]["lambda"] = 1.5.into(),
            &["not a valid checkpoint", "λ = 1.5 outside [0, 1]"],
        ),
        (
            "λ < 0",
            |c| c["state"]["lambda"] = (-0.1).into(),
            &["λ = -0.1 outside [0, 1]"],
        ),
        (
            "stage",
            |c| c["state"]["stage"] = 7.into(),
            &["stage 7", "1 stages"],
        ),
        (
            "pattern",
            |c| c["state"]["contact_pairs"] = serde_json::json!([[0, 100000]]),
            &["contact pattern couples DOFs 0 and 100000", "369 DOFs"],
        ),
        (
            "DOF",
            |c| c["state"]["q"][5] = serde_json::Value::Null,
            &["not a readable checkpoint", "line 1"],
        ),
    ];
    for (tag, edit, needles) in edits {
        let mut c: serde_json::Value = serde_json::from_str(&original).unwrap();
        edit(&mut c);
        std::fs::write(out.join("checkpoint.json"), c.to_string()).unwrap();
        let before = snapshot(&out);
        let (code, _, err) = resume(&path(TIP));
        assert_eq!(code, INPUT, "{tag}: {err}");
        assert!(!err.contains("panicked"), "{tag}: {err}");
        for n in *needles {
            assert!(err.contains(n), "{tag}: {n:?} not in {err}");
        }
        assert!(snapshot(&out) == before, "{tag}: files changed");
    }
    // The untouched checkpoint still resumes to the end.
    std::fs::write(out.join("checkpoint.json"), &original).unwrap();
    let (code, _, err) = resume(&path(TIP));
    assert_eq!(code, 0, "{err}");
}

/// The contact history of a checkpoint names filaments and tools of the model; another
/// scenario's checkpoint (contact between filaments that do not exist here) is refused.
#[test]
fn a_contact_history_of_another_model_is_refused() {
    let dir = out_dir("faults_resume_contact");
    let out = dir.join("out");
    let (code, _, err) = tela(&[
        "run",
        QUICK,
        "-o",
        out.to_str().unwrap(),
        "-q",
        "--max-steps",
        "1",
    ]);
    assert_eq!(code, MAX_STEPS, "{err}");
    let mut c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap())
            .unwrap();
    let friction = c["state"]["contact"]["friction"].as_array_mut().unwrap();
    assert!(!friction.is_empty());
    friction[0][0][0]["Filaments"]["b"] = 99.into();
    std::fs::write(out.join("checkpoint.json"), c.to_string()).unwrap();
    let before = snapshot(&out);
    let (code, _, err) = tela(&["run", QUICK, "-o", out.to_str().unwrap(), "-q", "--resume"]);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("contact history names filaments 0 and 99 (the model has 16 filaments and 9 lattice images)"),
        "{err}"
    );
    assert!(snapshot(&out) == before);
}

// ---- 4. output directories ----------------------------------------------------------------

/// A fresh run into a directory holding another run is refused (exit 6) and changes nothing —
/// neither its checkpoint nor its report; `--overwrite` replaces the old run: its files go
/// (frames and pictures the new run does not write included), other files stay.
#[test]
fn a_directory_holding_another_run_is_refused_unless_overwritten() {
    let dir = out_dir("faults_overwrite");
    let out = dir.join("out");
    let run = |extra: &[&str]| {
        let mut args = vec!["run", QUICK, "-o", out.to_str().unwrap(), "-q"];
        args.extend_from_slice(extra);
        tela(&args)
    };
    let (code, _, err) = run(&["--max-steps", "6"]);
    assert_eq!(code, MAX_STEPS, "{err}");
    std::fs::write(out.join("notes.txt"), "the user's own file").unwrap();
    let old_frame = out.join("filaments").join("filaments_000005.vtu");
    assert!(old_frame.is_file());
    let before = snapshot(&out);
    let (code, _, err) = run(&["--max-steps", "1"]);
    assert_eq!(code, OUTPUT_DIR, "{err}");
    assert!(
        err.contains("it holds another run")
            && err.contains("checkpoint.json")
            && err.contains("--overwrite"),
        "{err}"
    );
    assert!(
        snapshot(&out) == before,
        "a refused run changed the directory"
    );
    let (code, _, err) = run(&["--max-steps", "1", "--overwrite"]);
    assert_eq!(code, MAX_STEPS, "{err}");
    assert!(!old_frame.exists(), "the old run's frame 5 is still there");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "the user's own file"
    );
    assert_eq!(summary(&out)["steps"], 1);
    let pvd = std::fs::read_to_string(out.join("filaments.pvd")).unwrap();
    assert_eq!(pvd.matches("file=").count(), 1, "{pvd}");
    assert!(files_ending(&out, ".tmp").is_empty());
}

/// Two runs into one directory: the second is refused while the first holds it (exit 6, with
/// or without --overwrite), and the first, stopped by SIGTERM, ends as after Ctrl-C (exit 4,
/// summary written, last converged step kept, no temporary file left); its history was
/// appended to, never replaced.
#[test]
fn a_second_run_is_refused_and_sigterm_stops_like_ctrl_c() {
    use std::os::unix::fs::MetadataExt;
    let dir = out_dir("faults_two_runs");
    let out = dir.join("out");
    let f = long_scenario(&dir);
    let child = spawn_run(&f, &out);
    wait_for(&out.join("state.bin"));
    let history = out.join("history.csv");
    let inode = std::fs::metadata(&history).unwrap().ino();
    let lines = std::fs::read_to_string(&history).unwrap().lines().count();
    for extra in [&[][..], &["--overwrite"][..]] {
        let mut args = vec![
            "run",
            f.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ];
        args.extend_from_slice(extra);
        let (code, _, err) = tela(&args);
        assert_eq!(code, OUTPUT_DIR, "{err}");
        assert!(
            err.contains("another tela run is writing into it")
                && err.contains(&format!("process {}", child.id())),
            "{err}"
        );
    }
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(SIGNAL), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted");
    assert_eq!(s["stopped_by"], "signal");
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps > 0);
    let state = std::fs::read(out.join("state.bin")).unwrap();
    assert_eq!(u64::from_le_bytes(state[8..16].try_into().unwrap()), steps);
    assert!(std::fs::read_to_string(out.join("filaments.pvd"))
        .unwrap()
        .contains(&format!("filaments_{steps:06}.vtu")));
    assert!(files_ending(&out, ".tmp").is_empty());
    assert_eq!(
        std::fs::metadata(&history).unwrap().ino(),
        inode,
        "history.csv was replaced, not appended to"
    );
    let now = std::fs::read_to_string(&history).unwrap().lines().count();
    assert!(now > lines && now as u64 == steps + 1, "{lines} → {now}");
}

/// SIGHUP (the terminal closed) stops a run like Ctrl-C too.
#[test]
fn sighup_stops_like_ctrl_c() {
    let dir = out_dir("faults_sighup");
    let out = dir.join("out");
    let child = spawn_run(&long_scenario(&dir), &out);
    wait_for(&out.join("state.bin"));
    std::thread::sleep(Duration::from_millis(200));
    signal(&child, "HUP");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(SIGNAL),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(summary(&out)["stopped_by"], "signal");
}

/// Temporary files of an atomic write cut short (a killed run) are removed by the next run.
#[test]
fn stale_temporary_files_are_removed() {
    let dir = out_dir("faults_tmp");
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("filaments")).unwrap();
    std::fs::write(out.join("history.csv.tmp"), "partial").unwrap();
    std::fs::write(
        out.join("filaments").join("filaments_000003.vtu.tmp"),
        "partial",
    )
    .unwrap();
    let (code, _, err) = tela(&["run", TIP, "-o", out.to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(files_ending(&out, ".tmp").is_empty());
}

// ---- 7. history.csv -------------------------------------------------------------------------

/// An RFC 4180 reader: records of fields, quoted fields with doubled quotes and line breaks.
fn read_csv(text: &str) -> Vec<Vec<String>> {
    let (mut rows, mut row, mut field) = (Vec::new(), Vec::new(), String::new());
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    rows
}

/// A probe label holding a comma, a quote and a line break is one quoted field of the header;
/// every record has as many fields as the header.
#[test]
fn history_is_rfc_4180() {
    let dir = out_dir("faults_csv");
    let f = scenario(
        &dir,
        "labels.ron",
        TIP,
        &[(
            "label: \"tip\"),\n        NodeRotation",
            "label: \"tip, \\\"free\\\"\\nend\"),\n        NodeRotation",
        )],
    );
    let out = dir.join("out");
    let (code, _, err) = tela(&[
        "run",
        f.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows = read_csv(&std::fs::read_to_string(out.join("history.csv")).unwrap());
    assert_eq!(rows.len(), 11, "header and 10 steps");
    assert_eq!(rows[0][6], "tip, \"free\"\nend.ux");
    for r in &rows {
        assert_eq!(r.len(), rows[0].len(), "{r:?}");
    }
    assert_eq!(rows[10][0], "10");
    assert_eq!(rows[10][1], "load");
}
