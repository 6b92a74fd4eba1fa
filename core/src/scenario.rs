//! The scenario schema: one RON file names every plugin with its parameters and fully
//! determines a run. Parsing validates every plugin (see `registry`), so a scenario that loads
//! is one whose parameters are all admissible; [`Scenario::build`] then checks it against the
//! model it describes (names of filaments, nodes, conditions).
//!
//! RON extensions `implicit_some` and `unwrap_variant_newtypes` are always on: plugins read as
//! `Name(field: value, …)` and optional fields take plain values.

use crate::bc::BoundaryCondition;
use crate::beam::BeamModel;
use crate::error::{Error, Result};
use crate::load::LoadCase;
use crate::material::Material;
use crate::model::Model;
use crate::output::{Output, ParaView};
use crate::probe::Probe;
use crate::registry::Validate;
use crate::solver::Newton;
use crate::topology::Topology;
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// Units the numbers of the scenario are written in (recorded in the outputs; Tela itself is
/// unit-agnostic as long as they are consistent).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Units {
    pub length: String,
    pub force: String,
}

impl Default for Units {
    fn default() -> Self {
        Self {
            length: "mm".into(),
            force: "N".into(),
        }
    }
}

fn default_outputs() -> Vec<Box<dyn Output>> {
    vec![Box::new(ParaView::default())]
}

/// A whole simulation, as read from a `.ron` file.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What the scenario is (printed in the summary).
    pub title: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub units: Units,
    /// Generator of the filaments.
    pub topology: Box<dyn Topology>,
    pub material: Box<dyn Material>,
    pub beam: Box<dyn BeamModel>,
    #[serde(default)]
    pub conditions: Vec<Box<dyn BoundaryCondition>>,
    /// Contact between filaments and with rigid tools (none by default).
    #[serde(default)]
    pub contact: Option<crate::contact::ContactSettings>,
    pub load: Box<dyn LoadCase>,
    #[serde(default)]
    pub solver: Newton,
    #[serde(default = "default_outputs")]
    pub outputs: Vec<Box<dyn Output>>,
    #[serde(default)]
    pub probes: Vec<Box<dyn Probe>>,
}

fn strip(e: Error) -> String {
    match e {
        Error::Model { message, .. } => message,
        e => e.to_string(),
    }
}

/// A parsed scenario and where it came from.
pub struct Loaded {
    pub scenario: Scenario,
    pub path: PathBuf,
    pub text: String,
    /// SHA-256 of the file's bytes.
    pub hash: String,
}

fn options() -> ron::Options {
    ron::Options::default().with_default_extension(
        ron::extensions::Extensions::IMPLICIT_SOME
            | ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES,
    )
}

/// Parses any scenario fragment (a plugin, a list of conditions, …) with the scenario's RON
/// extensions.
pub fn parse_fragment<T: serde::de::DeserializeOwned>(
    text: &str,
) -> std::result::Result<T, ron::error::SpannedError> {
    options().from_str(text)
}

/// Writes any scenario fragment back to RON, in the syntax [`parse_fragment`] reads.
pub fn fragment_to_ron<T: Serialize + ?Sized>(value: &T) -> String {
    let cfg = ron::ser::PrettyConfig::default()
        .extensions(
            ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES
                | ron::extensions::Extensions::IMPLICIT_SOME,
        )
        .struct_names(true);
    ron::ser::to_string_pretty(value, cfg).unwrap_or_else(|e| format!("// cannot serialise: {e}"))
}

/// Parses scenario text; `path` is used in error messages.
pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
    let scenario: Scenario = options().from_str(text).map_err(|e| Error::Scenario {
        file: path.to_path_buf(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })?;
    scenario.solver.validate().map_err(|e| Error::Model {
        file: path.to_path_buf(),
        message: format!("solver: {e}"),
    })?;
    if let Some(c) = &scenario.contact {
        c.validate().map_err(|e| Error::Model {
            file: path.to_path_buf(),
            message: format!("contact: {e}"),
        })?;
    }
    Ok(scenario)
}

/// Reads and parses a scenario file.
pub fn load(path: &Path) -> Result<Loaded> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let scenario = parse(&text, path)?;
    let hash = sha2::Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    Ok(Loaded {
        scenario,
        path: path.to_path_buf(),
        text,
        hash,
    })
}

/// A scenario checked against its model: what `tela check` verifies and `tela run` solves.
pub struct Prepared {
    pub model: Model,
    pub stages: Vec<crate::load::Stage>,
    /// Probe columns, in order.
    pub columns: Vec<String>,
    /// Labels of the rigid tools, in order.
    pub tool_labels: Vec<Option<String>>,
}

impl Scenario {
    /// Builds the model and checks every condition and probe against it (names of filaments,
    /// nodes, stages and conditions); errors name the condition or probe.
    pub fn prepare(&self) -> Result<Prepared> {
        let model = self.build()?;
        let stages = self.load.stages();
        if stages.is_empty() {
            return Err(Error::model("the load case has no stages"));
        }
        let names: Vec<String> = stages.iter().map(|s| s.name.clone()).collect();
        let cx = crate::bc::BcContext {
            model: &model,
            stages: &names,
        };
        for (i, c) in self.conditions.iter().enumerate() {
            c.check(&cx).map_err(|e| {
                Error::model(format!(
                    "conditions[{i}] ({}): {}",
                    c.plugin_name(),
                    strip(e)
                ))
            })?;
        }
        let labels: Vec<Option<String>> = self
            .conditions
            .iter()
            .map(|c| c.label().map(str::to_string))
            .collect();
        let tool_labels: Vec<Option<String>> = self
            .contact
            .iter()
            .flat_map(|c| c.tools.iter().map(|t| t.label().map(str::to_string)))
            .collect();
        let names = crate::probe::Names {
            conditions: &labels,
            tools: &tool_labels,
        };
        let mut columns = Vec::new();
        for (i, p) in self.probes.iter().enumerate() {
            let cols = p.columns(&model, &names).map_err(|e| {
                Error::model(format!("probes[{i}] ({}): {}", p.plugin_name(), strip(e)))
            })?;
            columns.extend(cols);
        }
        Ok(Prepared {
            model,
            stages,
            columns,
            tool_labels,
        })
    }

    /// Serialises back to RON (the resolved scenario, defaults filled in).
    pub fn to_ron(&self) -> String {
        fragment_to_ron(self)
    }

    /// Generates the filaments and discretises them: the model the run solves.
    pub fn build(&self) -> Result<Model> {
        let specs = self.topology.filaments()?;
        if specs.is_empty() {
            return Err(Error::model("the topology generated no filaments"));
        }
        let layout = self.beam.layout();
        let mut names = HashSet::new();
        let mut filaments = Vec::with_capacity(specs.len());
        let mut reference = Vec::new();
        let mut elements = Vec::with_capacity(specs.len());
        let mut first_node = 0;
        for s in &specs {
            if !names.insert(s.name.clone()) {
                return Err(Error::model(format!(
                    "two filaments are named '{}'",
                    s.name
                )));
            }
            if !(s.section.radius > 0.0) || !(s.section.bundle >= 1.0) {
                return Err(Error::model(format!(
                    "filament '{}': radius must be > 0 and bundle ≥ 1 (got {}, {})",
                    s.name, s.section.radius, s.section.bundle
                )));
            }
            let dofs = self.beam.reference_dofs(s);
            debug_assert_eq!(dofs.len(), s.nodes.len() * layout.per_node);
            reference.extend_from_slice(&dofs);
            elements.push(self.beam.discretise(s, &*self.material)?);
            filaments.push(crate::model::Filament {
                name: s.name.clone(),
                first_node,
                n_nodes: s.nodes.len(),
                section: s.section,
                path: s.path.clone(),
                yarn: s.yarn,
            });
            first_node += s.nodes.len();
        }
        let mut model = Model {
            layout,
            filaments,
            reference,
            elements,
            stacking: self.topology.stacking(),
            bodies: Vec::new(),
            modulus: self.material.axial_modulus(),
        };
        // Rigid bodies declared by conditions (hierarchical conditions), after every filament.
        for (i, c) in self.conditions.iter().enumerate() {
            let specs = c.bodies(&model).map_err(|e| {
                Error::model(format!(
                    "conditions[{i}] ({}): {}",
                    c.plugin_name(),
                    strip(e)
                ))
            })?;
            for b in specs {
                model.add_body(b)?;
            }
        }
        Ok(model)
    }
}
