//! The worked example of `docs/writing-a-plugin.md`, compiled and run: a new boundary condition
//! written outside Tela's crates, chosen by name in a scenario, verified against theory. The
//! documentation quotes the code between the `tutorial` markers; a test checks that it does,
//! and that it quotes the library of its part 2 (`examples/power-law-contact`, built and run by
//! `tests/dynamic_plugin.rs`).

mod common;
use common::*;

// --- tutorial: begin
use tela::core::bc::BcContext;
use tela::core::prelude::*;

/// A linear elastic support of a node's centroid: f = −k (x − X), a spring to the ground.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Spring {
    /// The supported node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Spring stiffness k [force/length], the same in every direction.
    pub stiffness: f64,
}

impl Validate for Spring {
    fn validate(&self) -> Result<(), ParamError> {
        positive("stiffness", self.stiffness)
    }
}

register_plugin!(tela::core::bc::BoundaryCondition, Spring);

impl BoundaryCondition for Spring {
    fn check(&self, cx: &BcContext) -> Result<()> {
        cx.model.node(&self.node).map(|_| ())
    }

    fn loads(
        &self,
        cx: &BcContext,
        _ls: &LoadState,
        q: &[f64],
        f_ext: &mut [f64],
        mut tangent: Option<&mut dyn TangentSink>,
    ) {
        let m = cx.model;
        let n = m.node(&self.node).expect("checked");
        let u = m.position(q, n) - m.position(&m.reference, n);
        for c in 0..3 {
            let dof = m.dof(n, m.layout.position + c);
            f_ext[dof] -= self.stiffness * u[c];
            // The solver's tangent receives −∂f_ext/∂q = +k on the diagonal.
            if let Some(t) = tangent.as_deref_mut() {
                t.add(dof, dof, self.stiffness);
            }
        }
    }
}
// --- tutorial: end

/// A cantilever whose tip rests on a spring as stiff as the beam itself (k = 1/c, c the tip
/// compliance L³/3EI + L/GA) deflects half as much as without it.
#[test]
fn spring_supported_cantilever_deflects_as_theory_says() {
    let (e, nu, r, l, p) = (276000.0f64, 0.3f64, 0.5f64, 100.0f64, 0.001f64);
    let i = std::f64::consts::PI * r.powi(4) / 4.0;
    let ga = e / (2.0 * (1.0 + nu)) * std::f64::consts::PI * r * r;
    let c = l.powi(3) / (3.0 * e * i) + l / ga;
    let spring = format!(
        "Spring(node: (filament: \"beam\", at: End), stiffness: {:e}),\n        Force(",
        1.0 / c
    );
    let res = run_modified(
        "scenarios/verification/linear_bending.ron",
        &[("Force(", &spring)],
        "spring",
    );
    let w = -last(&res, "tip.uz");
    let expect = p * c / 2.0;
    assert!((w / expect - 1.0).abs() < 0.005, "{w} vs {expect}");
    assert!(tela::all_plugins()
        .iter()
        .any(|l| l.name == "Spring" && l.params.len() == 2));
}

#[test]
fn the_tutorial_quotes_this_file() {
    let src = std::fs::read_to_string(path("tests/tutorial_plugin.rs")).unwrap();
    let code = src
        .split("// --- tutorial: begin\n")
        .nth(1)
        .unwrap()
        .split("// --- tutorial: end")
        .next()
        .unwrap();
    let doc = std::fs::read_to_string(path("docs/writing-a-plugin.md")).unwrap();
    assert!(
        doc.contains(code.trim()),
        "docs/writing-a-plugin.md must quote the code of tests/tutorial_plugin.rs verbatim"
    );
}

#[test]
fn the_tutorial_quotes_the_library_example() {
    let src = std::fs::read_to_string(path("examples/power-law-contact/src/lib.rs")).unwrap();
    let code = src
        .split("// --- library tutorial: begin\n")
        .nth(1)
        .unwrap()
        .split("// --- library tutorial: end")
        .next()
        .unwrap();
    let manifest = std::fs::read_to_string(path("examples/power-law-contact/Cargo.toml")).unwrap();
    let doc = std::fs::read_to_string(path("docs/writing-a-plugin.md")).unwrap();
    assert!(
        doc.contains(code.trim()),
        "docs/writing-a-plugin.md must quote the code of examples/power-law-contact/src/lib.rs verbatim"
    );
    assert!(
        doc.contains(manifest.trim()),
        "docs/writing-a-plugin.md must quote examples/power-law-contact/Cargo.toml verbatim"
    );
}
