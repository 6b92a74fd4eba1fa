//! Plugins loaded from shared libraries (issue 13). The example library
//! `examples/power-law-contact` is built by cargo in the same command as the `tela` under test
//! (so that its stamp matches: same rustc, tela-core and build of the dependencies), loaded with
//! `--plugin` or a scenario's `plugins` list, selected by name in RON, and changes the result as
//! its formula says. Libraries that are missing, not libraries, not Tela plugins or built for
//! another Tela are refused with a clear error (exit code 1, never a crash).

mod common;
use common::*;
use sha2::Digest;
use std::env::consts::{DLL_PREFIX, DLL_SUFFIX};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// `target/<profile>`, where the binary under test is.
fn profile_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_tela"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn cargo(args: &[&str], target_dir: Option<&Path>) {
    let mut c = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    c.args(args).current_dir(root());
    if let Some(d) = target_dir {
        c.env("CARGO_TARGET_DIR", d);
    }
    let out = c.output().expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn library_file(dir: &Path, crate_name: &str) -> PathBuf {
    dir.join(format!("{DLL_PREFIX}{crate_name}{DLL_SUFFIX}"))
}

/// The example library, built (once per test binary) in the same cargo command as `tela`: the
/// binary is fresh, so only the library compiles, with the binary's dependency features.
fn example_library() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let dir = profile_dir();
        let profile = match dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") => "dev".to_string(),
            Some(p) => p.to_string(),
            None => "release".to_string(),
        };
        cargo(
            &[
                "build",
                "--profile",
                &profile,
                "-p",
                "tela",
                "-p",
                "power-law-contact",
            ],
            None,
        );
        library_file(&dir, "power_law_contact")
    })
}

/// The libraries of `tests/fixtures/libraries` (no dependencies), built once.
fn fixture(crate_name: &str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let target = profile_dir().parent().unwrap().join("fixture-libraries");
        cargo(
            &[
                "build",
                "--release",
                "--manifest-path",
                "tests/fixtures/libraries/Cargo.toml",
            ],
            Some(&target),
        );
        target.join("release")
    });
    library_file(dir, crate_name)
}

fn sha256(p: &Path) -> String {
    sha2::Sha256::digest(std::fs::read(p).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The example's scenario with another law, written into a fresh output directory.
fn plane_scenario(law: &str, tag: &str) -> (PathBuf, PathBuf) {
    let text = std::fs::read_to_string(path("examples/power-law-contact/plane.ron")).unwrap();
    let written = "PowerLaw(penalty: 1, width: 0.01, exponent: 2.5)";
    assert!(text.contains(written));
    let dir = out_dir(&format!("dynamic_plugin_{tag}"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("scenario.ron");
    std::fs::write(&file, text.replace(written, law)).unwrap();
    (file, dir)
}

/// Runs `tela run FILE -o DIR/out -q ARGS…` and returns the summary.
fn run_plane(file: &Path, dir: &Path, args: &[&str]) -> serde_json::Value {
    let out = dir.join("out");
    let mut all = vec![
        "run",
        file.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ];
    all.extend_from_slice(args);
    let (code, _, err) = tela(&all);
    assert_eq!(code, 0, "{all:?}: {err}");
    summary(&out)
}

/// Deepest penetration (length) and the plane's whole normal force of a plane run.
fn plane_figures(s: &serde_json::Value) -> (f64, f64) {
    let c = s["contact"].as_array().unwrap().last().unwrap();
    (
        c["max_penetration_ratio"].as_f64().unwrap() * 0.1,
        c["normal_force"].as_f64().unwrap(),
    )
}

/// A filament pressed onto a plane by q = 1 over L = 10: with the loaded power law
/// f_N = ε g₀ (−g/g₀)^m every contact point carries q, so −g = g₀ (q/(ε g₀))^{1/m}, for each
/// exponent and penalty; the plane carries q L. With ε/2 and m = 2 the law is the quadratic
/// regularisation of the built-in PenaltyCoulomb (f_N = ε g²/2g₀), so the penetration equals
/// that of `scenarios/verification/contact_plane.ron`. `summary.json` records the library.
#[test]
fn the_loaded_power_law_gives_the_penetration_of_its_formula() {
    let lib = example_library();
    let lib_s = lib.to_str().unwrap();
    let (e, r, q, l) = (276000.0f64, 0.1f64, 1.0f64, 10.0f64);
    let g0 = 0.01 * r;
    for (penalty, m) in [(1.0f64, 2.5f64), (1.0, 1.5), (0.5, 3.0)] {
        let law = format!("PowerLaw(penalty: {penalty:?}, width: 0.01, exponent: {m:?})");
        let (file, dir) = plane_scenario(&law, &format!("m{}", m * 10.0));
        let s = run_plane(&file, &dir, &["--plugin", lib_s]);
        let (pen, force) = plane_figures(&s);
        let expect = g0 * (q / (penalty * e * g0)).powf(1.0 / m);
        assert!(
            (pen / expect - 1.0).abs() < 1e-6,
            "{law}: penetration {pen}, formula {expect}"
        );
        assert!((force / (q * l) - 1.0).abs() < 1e-9, "{law}: force {force}");
        let libs = s["plugin_libraries"].as_array().unwrap();
        assert_eq!(libs.len(), 1);
        assert_eq!(
            libs[0]["path"].as_str().unwrap(),
            lib.canonicalize().unwrap().to_str().unwrap()
        );
        assert_eq!(libs[0]["sha256"].as_str().unwrap(), sha256(lib));
        assert_eq!(libs[0]["plugins"][0], "contact law 'PowerLaw'");
    }
    let (file, dir) = plane_scenario(
        "PowerLaw(penalty: 0.5, width: 0.01, exponent: 2)",
        "as_penalty_coulomb",
    );
    let (loaded, _) = plane_figures(&run_plane(&file, &dir, &["--plugin", lib_s]));
    let built_in = run("scenarios/verification/contact_plane.ron");
    let built_in = built_in
        .summary
        .contact
        .last()
        .unwrap()
        .max_penetration_ratio
        * r;
    assert!(
        (loaded / built_in - 1.0).abs() < 1e-6,
        "PowerLaw(ε/2, m = 2) {loaded} vs PenaltyCoulomb {built_in}"
    );
    let (file, dir) = plane_scenario(
        "PowerLaw(penalty: 1, width: 0.01, exponent: 2.5)",
        "no_library",
    );
    let (code, _, err) = tela(&["check", file.to_str().unwrap()]);
    assert_eq!(code, 1, "{}", dir.display());
    assert!(
        err.contains("unknown contact law 'PowerLaw', known: LinearPenalty, PenaltyCoulomb"),
        "{err}"
    );
}

/// A loaded plugin is named, listed and checked like a built-in one: in `tela plugins` (marked
/// with its library), in the list of an unknown name's error, and its parameters' errors name
/// the field, with the scenario's line and column.
#[test]
fn loaded_plugins_are_listed_and_checked_like_built_in_ones() {
    let lib = example_library();
    let lib_s = lib.to_str().unwrap();
    let (code, out, err) = tela(&["plugins", "--kind", "law", "--plugin", lib_s]);
    assert_eq!(code, 0, "{err}");
    let at = out.find("PowerLaw").expect("PowerLaw listed");
    let origin = format!(
        "(loaded from {})",
        lib.canonicalize().unwrap().to_str().unwrap()
    );
    assert!(out[at..].lines().nth(1).unwrap().contains(&origin), "{out}");
    assert!(!out[..at].contains("loaded from"), "{out}");
    let (code, md, _) = tela(&["plugins", "--markdown", "--plugin", lib_s]);
    assert_eq!(code, 0);
    assert!(md.contains("### `PowerLaw`") && md.contains("Loaded from `"));

    let (file, _) = plane_scenario("PowerLow(exponent: 2.5)", "typo");
    let (code, _, err) = tela(&["check", file.to_str().unwrap(), "--plugin", lib_s]);
    assert_eq!(code, 1);
    let expect = format!(
        "{}:21:14: unknown contact law 'PowerLow', known: LinearPenalty, PenaltyCoulomb, PowerLaw",
        file.display()
    );
    assert!(err.contains(&expect), "{err}\nexpected {expect}");

    let (file, _) = plane_scenario("PowerLaw(exponent: 0.5)", "bad_exponent");
    let (code, _, err) = tela(&["check", file.to_str().unwrap(), "--plugin", lib_s]);
    assert_eq!(code, 1);
    assert!(
        err.contains(&format!("{}:21:", file.display()))
            && err.contains(
                "in contact law 'PowerLaw': field `exponent`: must be at least 1, got 0.5"
            ),
        "{err}"
    );
}

/// A scenario's `plugins` list (relative to the scenario file) loads only with
/// `--allow-scenario-plugins`, or when `--plugin` loaded the same library; without, the error
/// names the entry's line and column and the flag.
#[test]
fn scenario_plugin_lists_need_the_permission_of_the_command_line() {
    let lib = example_library();
    let (file, dir) = plane_scenario("PowerLaw(exponent: 2.5)", "scenario_list");
    let copy = dir.join(lib.file_name().unwrap());
    std::fs::copy(lib, &copy).unwrap();
    let text = std::fs::read_to_string(&file).unwrap().replace(
        "    title:",
        &format!(
            "    plugins: [\"{}\"],\n    title:",
            copy.file_name().unwrap().to_str().unwrap()
        ),
    );
    std::fs::write(&file, text).unwrap();
    let f = file.to_str().unwrap();
    for command in ["check", "run"] {
        let out = dir.join("refused");
        let mut args = vec![command, f];
        if command == "run" {
            args.extend(["-o", out.to_str().unwrap()]);
        }
        let (code, _, err) = tela(&args);
        assert_eq!(code, 1, "{command}: {err}");
        assert!(
            err.contains(&format!(
                "{f}:8:16: the scenario loads the plugin library '"
            )) && err.contains("--allow-scenario-plugins"),
            "{command}: {err}"
        );
        assert!(!out.join("summary.json").exists());
    }
    let (code, _, err) = tela(&["check", f, "--allow-scenario-plugins"]);
    assert_eq!(code, 0, "{err}");
    let s = run_plane(&file, &dir, &["--allow-scenario-plugins"]);
    let libs = s["plugin_libraries"].as_array().unwrap();
    assert_eq!(
        libs[0]["path"].as_str().unwrap(),
        copy.canonicalize().unwrap().to_str().unwrap()
    );
    assert_eq!(libs[0]["sha256"].as_str().unwrap(), sha256(lib));
    // Loaded by --plugin already: the list needs no permission.
    let (code, _, err) = tela(&["check", f, "--plugin", copy.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
}

/// Each bad library gets its own message, prefixed with its path, and exit code 1: a missing
/// file, a text file named like a library, a real library without Tela's symbols, and one whose
/// stamp is another Tela's (its registration aborts the process if called: the stamp is
/// checked first). The stamp message says both builds, read from `tela plugins --stamp`.
#[test]
fn bad_libraries_are_refused_with_a_clear_error() {
    let dir = out_dir("dynamic_plugin_bad");
    std::fs::create_dir_all(&dir).unwrap();
    let text = dir.join("libtext.so");
    std::fs::write(&text, "not a library\n").unwrap();
    let missing = dir.join("libmissing.so");
    let cases = [
        (missing.clone(), "cannot open the plugin library: "),
        (text, "not a shared library this system can load ("),
        (
            fixture("not_a_plugin"),
            "not a Tela plugin library: it has no `tela_plugin_stamp` symbol",
        ),
        (
            fixture("forged_stamp"),
            "it was built against tela-core 0.0.1 with rustc 1.80.0 (051478957 2024-07-21), this tela is ",
        ),
    ];
    for (lib, message) in &cases {
        let l = lib.to_str().unwrap();
        let (code, _, err) = tela(&["plugins", "--plugin", l]);
        assert_eq!(code, 1, "{l}: {err}");
        let expect = format!("error: plugin library {l}: {message}");
        assert!(err.starts_with(&expect), "{err}\nexpected: {expect}");
    }
    let (_, stamp, _) = tela(&["plugins", "--stamp"]);
    let field = |k: &str| {
        stamp
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{k} ")))
            .unwrap()
            .to_string()
    };
    let (_, _, err) = tela(&[
        "plugins",
        "--plugin",
        fixture("forged_stamp").to_str().unwrap(),
    ]);
    let this = format!(
        "this tela is tela-core {} with {}; build 0000000000000000 (this tela: {}): ",
        field("tela-core"),
        field("rustc"),
        field("build")
    );
    assert!(err.contains(&this), "{err}\nexpected: {this}");
    // The same refusal from `run` and `check`, before the scenario is read.
    for command in ["run", "check"] {
        let (code, _, err) = tela(&[
            command,
            "no-such-scenario.ron",
            "--plugin",
            missing.to_str().unwrap(),
        ]);
        assert_eq!(code, 1);
        assert!(err.starts_with("error: plugin library "), "{err}");
    }
}
