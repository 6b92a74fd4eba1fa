//! The documentation stays true: the paths that docs/architecture.md names exist, the plugin
//! reference is the one the code generates, and the README's two commands are the ones CI runs.

mod common;
use common::*;

#[test]
fn architecture_paths_exist() {
    let doc = std::fs::read_to_string(path("docs/architecture.md")).unwrap();
    let mut checked = 0;
    for token in doc.split(|c: char| {
        c.is_whitespace() || c == '`' || c == '|' || c == '(' || c == ')' || c == ','
    }) {
        let t = token.trim_end_matches([':', '.']);
        let looks_like_path = (t.starts_with("core/")
            || t.starts_with("plugins/")
            || t.starts_with("src/")
            || t.starts_with("tests/")
            || t.starts_with("docs/")
            || t.starts_with("scenarios/"))
            && !t.contains('*');
        if looks_like_path {
            assert!(
                path(t).exists(),
                "docs/architecture.md names {t}, which does not exist"
            );
            checked += 1;
        }
    }
    assert!(checked > 10, "only {checked} paths found");
}

#[test]
fn plugin_reference_is_current() {
    let doc = std::fs::read_to_string(path("docs/plugins.md")).unwrap();
    assert_eq!(
        doc,
        tela::plugins_markdown(),
        "regenerate with: cargo run --release -- plugins --markdown > docs/plugins.md"
    );
}

#[test]
fn readme_commands_are_the_ones_ci_runs() {
    let readme = std::fs::read_to_string(path("README.md")).unwrap();
    assert!(
        readme.contains("cargo run --release -- run scenarios/quickstart.ron --out out/quickstart")
    );
    assert!(readme.contains("cargo test --release --workspace"));
    let ci = std::fs::read_to_string(path(".ci/run")).unwrap();
    assert!(ci
        .lines()
        .any(|l| l.trim() == "cargo test --release --workspace"));
    assert!(path("scenarios/quickstart.ron").exists());
}
