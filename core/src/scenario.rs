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
    /// Plugin libraries the scenario needs, relative to the scenario file (loaded before the
    /// rest is read, and only when the command line allows it: `--allow-scenario-plugins`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plugins: Vec<PathBuf>,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub units: Units,
    /// The finished run this one starts from (`start_from: (run: "…", scenario: "…")`, paths
    /// relative to this file): its state is the start, its stages are done ([`crate::start`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_from: Option<crate::start::StartFrom>,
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

/// The size of a built model (its filaments' nodes, centreline length and smallest radius).
fn model_size(model: &Model) -> crate::limits::TopologySize {
    let q = &model.reference;
    crate::limits::TopologySize {
        filaments: model.filaments.len() as f64,
        nodes: model.n_nodes() as f64,
        length: (0..model.filaments.len())
            .map(|f| {
                let fil = &model.filaments[f];
                (fil.first_node + 1..fil.first_node + fil.n_nodes)
                    .map(|n| (model.position(q, n) - model.position(q, n - 1)).norm())
                    .sum::<f64>()
            })
            .sum(),
        min_radius: model.smallest_radius(),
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

/// Byte offset of a 1-based (line, column) position of `text` (columns in characters).
fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let mut at = 0;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            return at
                + l.char_indices()
                    .nth(col.saturating_sub(1))
                    .map_or(l.len(), |(o, _)| o);
        }
        at += l.len();
    }
    text.len()
}

/// The parser's message, made plain where it misleads: a file that ends before the scenario
/// does ("unexpected end of file"), a decimal number where an integer is expected.
fn parse_message(text: &str, e: &ron::error::SpannedError) -> String {
    let message = e.code.to_string();
    let end = offset_of(text, e.span.end.line, e.span.end.col).min(text.len());
    let start = offset_of(text, e.span.start.line, e.span.start.col).min(text.len());
    let rest_is_blank = |o: usize| {
        text.get(o..).is_some_and(|r| {
            r.lines()
                .all(|l| l.trim().is_empty() || l.trim().starts_with("//"))
        })
    };
    let unterminated = message.ends_with("Expected end of string")
        && text[start.min(text.len())..].matches('"').count() <= 1;
    if matches!(e.code, ron::error::Error::Eof) || unterminated || rest_is_blank(end.max(start)) {
        // The parser's own message would name what it read last ("unknown beam model
        // 'Enh'"), which is only the file's truncated end.
        return "unexpected end of file: the scenario is incomplete (truncated?)".to_string();
    }
    // `elements: 2.5`: the integer `2` was read, then `.5` left over.
    let after = &text[start..];
    let before = &text[..start];
    if before.ends_with(|c: char| c.is_ascii_digit())
        && (after.starts_with('.') || after.starts_with('e') || after.starts_with('E'))
    {
        let num_start = before
            .rfind(|c: char| !(c.is_ascii_digit() || c == '-' || c == '+'))
            .map_or(0, |i| i + 1);
        let num_end = start
            + after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+'))
                .unwrap_or(after.len());
        return format!(
            "an integer is expected here, found `{}`",
            &text[num_start..num_end]
        );
    }
    message
}

/// Parses scenario text; `path` is used in error messages. A UTF-8 byte-order mark is skipped.
pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let scenario: Scenario = options().from_str(text).map_err(|e| Error::Scenario {
        file: path.to_path_buf(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: parse_message(text, &e),
    })?;
    let mut scenario = scenario;
    if let Some(sf) = &mut scenario.start_from {
        sf.base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    }
    // Plugins are checked finite as they are read; the settings that are not plugins here.
    crate::finite::check_finite(&scenario.solver)
        .and_then(|()| scenario.solver.validate())
        .map_err(|e| Error::Model {
            file: path.to_path_buf(),
            message: format!("solver: {e}"),
        })?;
    if let Some(c) = &scenario.contact {
        crate::finite::check_finite(c)
            .and_then(|()| c.validate())
            .map_err(|e| Error::Model {
                file: path.to_path_buf(),
                message: format!("contact: {e}"),
            })?;
    }
    Ok(scenario)
}

/// Reads and parses a scenario file; a `plugins` list is refused (see [`load_allowing`]).
pub fn load(path: &Path) -> Result<Loaded> {
    load_allowing(path, false)
}

/// Reads a scenario file, loads the plugin libraries its `plugins` list names (when
/// `allow_plugins`; a library already loaded, by `--plugin`, needs no permission) and parses it.
pub fn load_allowing(path: &Path, allow_plugins: bool) -> Result<Loaded> {
    let text = crate::limits::read_bounded(path, crate::limits::MAX_SCENARIO_BYTES, "scenario")?;
    if text.contains("plugins") {
        load_listed_libraries(&text, path, allow_plugins)?;
    }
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

/// Reads the scenario's `plugins` list alone (every other field skipped) and loads each
/// library as it is read, so that an error names the entry's line and column.
fn load_listed_libraries(text: &str, path: &Path, allow: bool) -> Result<()> {
    use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};
    use std::fmt;
    #[derive(Clone, Copy)]
    struct Cx<'a> {
        base: &'a Path,
        allow: bool,
    }
    struct Head<'a>(Cx<'a>);
    impl<'de> DeserializeSeed<'de> for Head<'_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            d.deserialize_struct("Scenario", &["plugins"], self)
        }
    }
    impl<'de> Visitor<'de> for Head<'_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a scenario")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> std::result::Result<(), A::Error> {
            while let Some(key) = m.next_key::<String>()? {
                if key == "plugins" {
                    m.next_value_seed(List(self.0))?;
                } else {
                    m.next_value::<IgnoredAny>()?;
                }
            }
            Ok(())
        }
    }
    struct List<'a>(Cx<'a>);
    impl<'de> DeserializeSeed<'de> for List<'_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            d.deserialize_seq(self)
        }
    }
    impl<'de> Visitor<'de> for List<'_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a list of plugin library paths")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> std::result::Result<(), A::Error> {
            while s.next_element_seed(Library(self.0))?.is_some() {}
            Ok(())
        }
    }
    struct Library<'a>(Cx<'a>);
    impl<'de> DeserializeSeed<'de> for Library<'_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            let written = String::deserialize(d)?;
            let lib = self.0.base.join(&written);
            if !self.0.allow && !crate::library::is_loaded(&lib) {
                return Err(de::Error::custom(format!(
                    "the scenario loads the plugin library '{written}', which runs its code: pass --allow-scenario-plugins to allow the scenario's libraries, or load it with --plugin {}",
                    lib.display()
                )));
            }
            crate::library::load(&lib).map_err(de::Error::custom)?;
            Ok(())
        }
    }
    use serde::Deserializer;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let base = path.parent().unwrap_or(Path::new("."));
    let mut de = ron::Deserializer::from_str_with_options(text, &options()).map_err(|e| {
        Error::Scenario {
            file: path.to_path_buf(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: parse_message(text, &e),
        }
    })?;
    match Head(Cx { base, allow }).deserialize(&mut de) {
        Ok(()) => Ok(()),
        // A library that fails is reported at its entry; other syntax errors are left to the
        // full parse, whose messages know the scenario's fields.
        Err(e) => {
            let spanned = de.span_error(e);
            match &spanned.code {
                ron::error::Error::Message(m) => Err(Error::Scenario {
                    file: path.to_path_buf(),
                    line: spanned.span.start.line,
                    column: spanned.span.start.col,
                    message: m.clone(),
                }),
                _ => Ok(()),
            }
        }
    }
}

/// A scenario checked against its model: what `tela check` verifies and `tela run` solves.
pub struct Prepared {
    pub model: Model,
    pub stages: Vec<crate::load::Stage>,
    /// Probe columns, in order.
    pub columns: Vec<String>,
    /// Labels of the rigid tools, in order.
    pub tool_labels: Vec<Option<String>>,
    /// The model's size and least memory (see `limits`).
    pub estimate: crate::limits::Estimate,
    /// The run this one starts from (`start_from`), as its scenario tells.
    pub start: Option<crate::start::StartScenario>,
    /// Index in `stages` of the load case's first stage (those before are the start run's).
    pub first_stage: usize,
}

impl Scenario {
    /// Builds the model and checks every condition and probe against it (names of filaments,
    /// nodes, stages and conditions); errors name the condition or probe.
    pub fn prepare(&self) -> Result<Prepared> {
        let model = self.build()?;
        if self.load.stages().is_empty() {
            return Err(Error::model("the load case has no stages"));
        }
        let start = crate::start::start_scenario(self, 0)?;
        let (stages, first_stage) = crate::start::stages_after(start.as_ref(), self.load.stages())?;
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
        {
            let ls0 = crate::bc::LoadState {
                stage: 0,
                stage_name: &names[0],
                lambda: 0.0,
            };
            crate::solver::preflight::prescribed_dofs(&model, &self.conditions, &cx, &ls0)?;
        }
        let labels: Vec<Option<String>> = self
            .conditions
            .iter()
            .map(|c| c.label().map(str::to_string))
            .collect();
        let mut tool_labels: Vec<Option<String>> = self
            .contact
            .iter()
            .flat_map(|c| c.tools.iter().map(|t| t.label().map(str::to_string)))
            .collect();
        // The load case's own tools (placed here at the reference; the run places them at its
        // start state): their names, for probes.
        let load_tools = self
            .load
            .tools(&crate::load::LoadContext {
                model: &model,
                q: &model.reference,
                stages: &names,
                first_tool: tool_labels.len(),
                units: &self.units,
            })
            .map_err(|e| {
                Error::model(format!("load ({}): {}", self.load.plugin_name(), strip(e)))
            })?;
        if !load_tools.is_empty() && self.contact.is_none() {
            return Err(Error::model(format!(
                "load ({}): its tools need contact: add `contact: (law: …)`",
                self.load.plugin_name()
            )));
        }
        for t in &load_tools {
            t.check(&names)?;
        }
        tool_labels.extend(load_tools.iter().map(|t| t.label().map(str::to_string)));
        let names = crate::probe::Names {
            conditions: &labels,
            tools: &tool_labels,
        };
        self.unique_names(&labels, &tool_labels)?;
        let mut columns: Vec<String> = Vec::new();
        let mut owner = std::collections::HashMap::new();
        for (i, p) in self.probes.iter().enumerate() {
            let cols = p.columns(&model, &names).map_err(|e| {
                Error::model(format!("probes[{i}] ({}): {}", p.plugin_name(), strip(e)))
            })?;
            for c in &cols {
                if let Some(j) = owner.insert(c.clone(), i) {
                    return Err(Error::model(format!(
                        "probes[{j}] ({}) and probes[{i}] ({}) both write the column '{c}'; give them different labels",
                        self.probes[j].plugin_name(),
                        p.plugin_name()
                    )));
                }
            }
            columns.extend(cols);
        }
        let estimate = self.estimate(&model_size(&model));
        Ok(Prepared {
            model,
            stages,
            columns,
            tool_labels,
            estimate,
            start,
            first_stage,
        })
    }

    /// Names are identities: two conditions or two tools with the same name, or two outputs
    /// writing the same series, are refused (a probe of a name would see only one of them).
    fn unique_names(&self, conditions: &[Option<String>], tools: &[Option<String>]) -> Result<()> {
        fn first_repeat(names: &[Option<String>]) -> Option<(usize, usize, &str)> {
            let mut seen = std::collections::HashMap::new();
            for (i, n) in names.iter().enumerate() {
                if let Some(n) = n {
                    if let Some(j) = seen.insert(n.as_str(), i) {
                        return Some((j, i, n));
                    }
                }
            }
            None
        }
        if let Some((j, i, n)) = first_repeat(conditions) {
            return Err(Error::model(format!(
                "conditions[{j}] ({}) and conditions[{i}] ({}) are both named '{n}'; names are identities (probes and reports refer to them)",
                self.conditions[j].plugin_name(),
                self.conditions[i].plugin_name()
            )));
        }
        if let Some((j, i, n)) = first_repeat(tools) {
            let tools = self.contact.as_ref().map_or(&[][..], |c| &c.tools[..]);
            return Err(Error::model(format!(
                "contact.tools[{j}] ({}) and contact.tools[{i}] ({}) are both named '{n}'; names are identities (probes and reports refer to them)",
                tools[j].plugin_name(),
                tools[i].plugin_name()
            )));
        }
        let mut seen = std::collections::HashMap::new();
        for s in self.load.series() {
            if let Some((i, o)) = self
                .outputs
                .iter()
                .enumerate()
                .find(|(_, o)| o.series().contains(&s))
            {
                return Err(Error::model(format!(
                    "outputs[{i}] ({}) writes {s}, which the load case ({}) writes; give it another name",
                    o.plugin_name(),
                    self.load.plugin_name()
                )));
            }
        }
        for (i, o) in self.outputs.iter().enumerate() {
            for s in o.series() {
                if let Some(j) = seen.insert(s.clone(), i) {
                    if j != i {
                        return Err(Error::model(format!(
                            "outputs[{j}] ({}) and outputs[{i}] ({}) both write {s}; give them different names",
                            self.outputs[j].plugin_name(),
                            o.plugin_name()
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// Serialises back to RON (the resolved scenario, defaults filled in).
    pub fn to_ron(&self) -> String {
        fragment_to_ron(self)
    }

    /// The least memory of a model of this size with this scenario's beam and contact.
    pub fn estimate(&self, size: &crate::limits::TopologySize) -> crate::limits::Estimate {
        let spacing = self
            .contact
            .as_ref()
            .filter(|c| c.between_filaments || !c.tools.is_empty())
            .map(|c| c.spacing);
        crate::limits::Estimate::new(size, self.beam.layout().per_node, spacing)
    }

    /// Generates the filaments and discretises them: the model the run solves. A model the
    /// machine's memory cannot hold is refused before it is generated (from the topology's
    /// [`Topology::size`]) or, for a topology that cannot tell, right after.
    pub fn build(&self) -> Result<Model> {
        let memory = crate::limits::machine_memory();
        if let Some(size) = self.topology.size() {
            self.estimate(&size).admit(memory).map_err(|e| {
                Error::model(format!(
                    "topology ({}): {}",
                    self.topology.plugin_name(),
                    strip(e)
                ))
            })?;
        }
        let specs = self.topology.filaments()?;
        {
            let size = crate::limits::TopologySize {
                filaments: specs.len() as f64,
                nodes: specs.iter().map(|s| s.nodes.len() as f64).sum(),
                length: specs
                    .iter()
                    .map(|s| {
                        s.nodes
                            .windows(2)
                            .map(|w| (w[1] - w[0]).norm())
                            .sum::<f64>()
                    })
                    .sum(),
                min_radius: specs
                    .iter()
                    .map(|s| s.section.radius)
                    .fold(f64::INFINITY, f64::min),
            };
            self.estimate(&size).admit(memory).map_err(|e| {
                Error::model(format!(
                    "topology ({}): {}",
                    self.topology.plugin_name(),
                    strip(e)
                ))
            })?;
        }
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
            if let Some(n) = s
                .nodes
                .iter()
                .position(|x| !x.iter().all(|v| v.is_finite()))
            {
                return Err(Error::model(format!(
                    "filament '{}': node {n} is not finite ({:?}); check the topology's coordinates",
                    s.name, s.nodes[n]
                )));
            }
            if let Some(n) = s
                .directors
                .iter()
                .position(|d| !d.iter().all(|v| v.iter().all(|c| c.is_finite())))
            {
                return Err(Error::model(format!(
                    "filament '{}': the directors of node {n} are not finite; check the topology's directions",
                    s.name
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
            beam: self.beam.plugin_name().to_string(),
            layout,
            filaments,
            reference,
            elements,
            stacking: self.topology.stacking(),
            periods: self.topology.periods(),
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

/// Where in the scenario text the plugin a message names is written: for a message starting
/// with `conditions[3]`, `probes[0]`, `outputs[1]`, `contact.tools[2]` or `topology`, `solver`,
/// `contact` (what model, solver and contact errors start with), the 1-based line and column of
/// that entry. A light scan of the RON text (strings and comments skipped), so that an error
/// found after parsing still points into the file.
pub fn locate(text: &str, message: &str) -> Option<(usize, usize)> {
    let head = message.split([' ', ':']).next()?;
    let mut path: Vec<(&str, Option<usize>)> = Vec::new();
    for part in head.split('.') {
        match part.split_once('[') {
            Some((k, i)) => path.push((k, Some(i.trim_end_matches(']').parse().ok()?))),
            None => path.push((part, None)),
        }
    }
    if !matches!(
        path.first()?.0,
        "conditions"
            | "probes"
            | "outputs"
            | "contact"
            | "topology"
            | "solver"
            | "material"
            | "beam"
            | "load"
            | "start_from"
    ) {
        return None;
    }
    let b = text.as_bytes();
    // Offsets of significant characters with their depth, comments and strings skipped.
    let mut depth = 0usize;
    let mut i = 0;
    // The depth at which the current path component's key is searched, and the component.
    let mut want_depth = 1;
    let mut comp = 0;
    let mut in_list: Option<(usize, usize)> = None; // (list depth, elements seen)
    let line_col = |o: usize| {
        let before = &text[..o];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    };
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
            continue;
        }
        if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            continue;
        }
        if let Some((ld, seen)) = in_list {
            // Looking for element `index` of the list opened at depth `ld`.
            let index = path[comp].1?;
            if depth == ld && !c.is_ascii_whitespace() && c != b',' && c != b']' {
                if seen == index {
                    if comp + 1 == path.len() {
                        return Some(line_col(i));
                    }
                    comp += 1;
                    want_depth = ld + 1;
                    in_list = None;
                    continue;
                }
            }
            if depth == ld && c == b',' {
                in_list = Some((ld, seen + 1));
            }
            if depth == ld && c == b']' {
                return None;
            }
        } else if depth == want_depth && (c.is_ascii_alphabetic() || c == b'_') {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let word = &text[start..i];
            let mut j = i;
            while j < b.len() && b[j].is_ascii_whitespace() {
                j += 1;
            }
            if b.get(j) == Some(&b':') && word == path[comp].0 {
                let mut k = j + 1;
                while k < b.len() && b[k].is_ascii_whitespace() {
                    k += 1;
                }
                match path[comp].1 {
                    None if comp + 1 == path.len() => return Some(line_col(k)),
                    None => {
                        // A nested key: inside the value's parentheses.
                        comp += 1;
                        want_depth += 1;
                    }
                    Some(_) => {
                        if b.get(k) != Some(&b'[') {
                            return None;
                        }
                        in_list = Some((want_depth + 1, 0));
                    }
                }
                i = k;
            }
            continue;
        }
        match c {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    None
}

#[cfg(test)]
mod locate_tests {
    use super::locate;

    #[test]
    fn finds_the_entry_a_message_names() {
        let text = "// c\nScenario(\n  title: \"a, [b]\",\n  conditions: [\n    Clamp(name: \"x\"),\n    Force(f: (0, 0)), // [\n    Clamp(),\n  ],\n  contact: (law: L, tools: [A(), B()]),\n  probes: [P],\n)";
        assert_eq!(locate(text, "conditions[0] (Clamp): no"), Some((5, 5)));
        assert_eq!(locate(text, "conditions[2] (Clamp): no"), Some((7, 5)));
        assert_eq!(locate(text, "conditions[3] (Clamp): no"), None);
        assert_eq!(locate(text, "contact.tools[1] (B) and"), Some((9, 34)));
        assert_eq!(locate(text, "probes[0] (P): x"), Some((10, 12)));
        assert_eq!(locate(text, "contact: x"), Some((9, 12)));
        assert_eq!(locate(text, "the model"), None);
    }
}
