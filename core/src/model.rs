//! The discrete model: filaments, their nodes and degrees of freedom, and their element sets.
//!
//! Node `n` of the model owns DOFs `n*p .. (n+1)*p`, `p` = [`DofLayout::per_node`], set by the
//! beam model (9 for the director beam: centroid, d₁, d₂). Nodes are numbered filament by
//! filament, so that a filament's DOFs are one contiguous range: assembly runs filaments in
//! parallel on disjoint slices and stays deterministic.

use crate::beam::ElementSet;
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// What the DOFs of a node mean, as declared by the beam model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DofLayout {
    pub per_node: usize,
    /// Offset of the centroid position (3 components).
    pub position: usize,
    /// Offsets of the directors (3 components each); empty for models without directors.
    pub directors: Vec<usize>,
    /// Offset of an incremental rotation vector θ (3 unknowns), for models with rigid sections
    /// and rotational DOFs: the section is R = exp(θ̂) R_c (`crate::rotation`), its directors
    /// the columns of R.
    pub rotation: Option<usize>,
    /// Offset of the stored orientation R_c (a unit quaternion w, x, y, z) that goes with
    /// `rotation`: part of the configuration, not an unknown (never free; the beam model
    /// updates it in `ElementSet::update_node`).
    pub orientation: Option<usize>,
}

/// What a component of a node's DOFs is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DofKind {
    /// Component (0..3) of the centroid position.
    Position(usize),
    /// Director i, component (0..3).
    Director(usize, usize),
    /// Component (0..3) of the incremental rotation vector θ.
    Rotation(usize),
    /// Component (0..4) of the stored orientation quaternion (not an unknown).
    Orientation(usize),
    /// Anything else the beam model declares.
    Other,
}

impl DofLayout {
    /// What component `k` (0..per_node) of a node is.
    pub fn kind(&self, k: usize) -> DofKind {
        if (self.position..self.position + 3).contains(&k) {
            return DofKind::Position(k - self.position);
        }
        if let Some(o) = self.rotation.filter(|&o| (o..o + 3).contains(&k)) {
            return DofKind::Rotation(k - o);
        }
        if let Some(o) = self.orientation.filter(|&o| (o..o + 4).contains(&k)) {
            return DofKind::Orientation(k - o);
        }
        match self.directors.iter().position(|&o| (o..o + 3).contains(&k)) {
            Some(i) => DofKind::Director(i, k - self.directors[i]),
            None => DofKind::Other,
        }
    }

    /// The orientation R = exp(θ̂) R_c of a node's section from its DOFs `node` (the node's
    /// `per_node` values), for a layout with rotational DOFs; `None` otherwise.
    pub fn orientation_of(&self, node: &[f64]) -> Option<Matrix3<f64>> {
        let (r, o) = (self.rotation?, self.orientation?);
        let theta = Vector3::new(node[r], node[r + 1], node[r + 2]);
        Some(crate::rotation::orientation(&theta, &node[o..o + 4]))
    }

    /// What the nodes carry, for messages.
    pub fn describe(&self) -> &'static str {
        match (self.directors.len(), self.rotation) {
            (2.., _) => "a centroid and two directors",
            (_, Some(_)) => "a centroid and a rotation (rigid sections, no director DOFs)",
            _ => "a centroid only",
        }
    }
}

/// Cross-section of a filament or macro-filament.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// Radius of the (macro-)filament [length]: r_M = √N_f · r_f for a macro-filament (eq. 3).
    pub radius: f64,
    /// Number N_f of real filaments in the bundle; 1 for a solid filament. Bending and torsion
    /// use I* = N_f · I_f = I_M / N_f (eq. 4); axial stiffness stays that of the full section.
    pub bundle: f64,
}

/// A filament as a topology produces it: reference nodes and orthonormal directors.
#[derive(Debug, Clone)]
pub struct FilamentSpec {
    pub name: String,
    /// Reference centroid positions, one per node, in order along the filament.
    pub nodes: Vec<Vector3<f64>>,
    /// Reference directors (D₁, D₂) at each node: unit, orthogonal, normal to the centreline.
    pub directors: Vec<[Vector3<f64>; 2]>,
    pub section: Section,
    /// Place in the hierarchy, outermost first, e.g. `["weft", "column 3", "yarn 12"]`.
    pub path: Vec<String>,
    /// Index of the yarn the filament belongs to (for the stacking order), if any.
    pub yarn: Option<usize>,
}

impl FilamentSpec {
    /// A straight filament from `a` to `b` with `elements` elements; `d1_hint` is projected
    /// normal to the axis to give D₁ (the axis most orthogonal to the filament if it is `None`).
    pub fn straight(
        name: impl Into<String>,
        a: Vector3<f64>,
        b: Vector3<f64>,
        elements: usize,
        section: Section,
        d1_hint: Option<Vector3<f64>>,
    ) -> Result<Self> {
        let name = name.into();
        let axis = b - a;
        if !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
            return Err(Error::model(format!(
                "filament '{name}': its end points must be finite, got {:?} and {:?}",
                a, b
            )));
        }
        if !(axis.norm() > 0.0) || elements == 0 {
            return Err(Error::model(format!(
                "filament '{name}': needs a positive length and at least one element"
            )));
        }
        let t = axis.normalize();
        let (d1, d2) = frame_normal_to(t, d1_hint);
        let nodes = (0..=elements)
            .map(|i| a + axis * (i as f64 / elements as f64))
            .collect();
        Ok(Self {
            name,
            nodes,
            directors: vec![[d1, d2]; elements + 1],
            section,
            path: Vec::new(),
            yarn: None,
        })
    }
}

/// An orthonormal pair (D₁, D₂) normal to the unit vector `t`, with D₁ ∥ the normal part of
/// `hint` (or of the coordinate axis least aligned with `t`). D₁ × D₂ = t.
pub fn frame_normal_to(
    t: Vector3<f64>,
    hint: Option<Vector3<f64>>,
) -> (Vector3<f64>, Vector3<f64>) {
    let pick = |h: Vector3<f64>| {
        let p = h - t * t.dot(&h);
        (p.norm() > 1e-8 * h.norm().max(1e-300)).then(|| p.normalize())
    };
    let d1 = hint.and_then(pick).unwrap_or_else(|| {
        let i = t.iamin();
        let mut e = Vector3::zeros();
        e[i] = 1.0;
        // A finite unit t is never parallel to its least aligned axis; a non-finite t gives
        // non-finite directors, which the model's build reports.
        pick(e).unwrap_or(e)
    });
    let d2 = t.cross(&d1);
    (d1, d2)
}

/// Where on a filament: its first node, its last node, or a node index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NodeAt {
    Start,
    End,
    Node(usize),
}

/// A node named in a scenario: `(filament: "beam", at: End)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeRef {
    pub filament: String,
    pub at: NodeAt,
}

/// A filament of the model.
#[derive(Debug, Clone)]
pub struct Filament {
    pub name: String,
    pub first_node: usize,
    pub n_nodes: usize,
    pub section: Section,
    pub path: Vec<String>,
    pub yarn: Option<usize>,
}

pub struct Model {
    /// Name of the beam model (for messages).
    pub beam: String,
    pub layout: DofLayout,
    pub filaments: Vec<Filament>,
    /// Reference DOF values (the configuration Ω₀), `n_nodes * per_node`.
    pub reference: Vec<f64>,
    /// One element set per filament, same order.
    pub elements: Vec<Box<dyn ElementSet>>,
    /// The weave pattern of the topology, if it has one.
    pub stacking: Option<std::sync::Arc<dyn crate::topology::StackingOrder>>,
    /// The lattice vectors of a periodic cell (`Topology::periods`; empty for free borders).
    pub periods: Vec<Vector3<f64>>,
    /// Rigid bodies (auxiliary nodes after the filaments' nodes), in creation order.
    pub bodies: Vec<Body>,
    /// The material's axial modulus, the scale of penalties (contact, constraints).
    pub modulus: f64,
}

/// A rigid body of the hierarchical conditions (paper §2.4.2): an auxiliary node, numbered after
/// every filament node, holding the master position M in the layout's position slot and the
/// directions D₁, D₂ in its two director slots (D₃ = D₁ × D₂). This is the paper's master node
/// with three directional nodes, stored as one node of the beam layout (docs/architecture.md).
#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    pub node: usize,
}

/// A rigid body to create: its name, master position and directions D₁, D₂ at the reference.
#[derive(Debug, Clone)]
pub struct BodySpec {
    pub name: String,
    pub position: Vector3<f64>,
    pub directions: [Vector3<f64>; 2],
}

impl Model {
    /// What DOF `d` is, for messages: "filament 'weft 3/mf 2' node 4 centroid y",
    /// "rigid body 'weft/column 0@start' direction D₁ z".
    pub fn describe_dof(&self, d: usize) -> String {
        let p = self.layout.per_node;
        let (node, k) = (d / p, d % p);
        let xyz = ["x", "y", "z"];
        let part = |body: bool| match self.layout.kind(k) {
            DofKind::Position(c) => {
                format!("{} {}", if body { "master" } else { "centroid" }, xyz[c])
            }
            DofKind::Director(i, c) => format!(
                "{} {}{} {}",
                if body { "direction" } else { "director" },
                if body { "D" } else { "d" },
                ["₁", "₂", "₃"][i.min(2)],
                xyz[c]
            ),
            DofKind::Rotation(c) => format!("rotation θ {}", xyz[c]),
            DofKind::Orientation(c) => format!("orientation q{c}"),
            DofKind::Other => format!("component {k}"),
        };
        if let Some(f) = self
            .filaments
            .iter()
            .find(|f| (f.first_node..f.first_node + f.n_nodes).contains(&node))
        {
            return format!(
                "filament '{}' node {} {}",
                f.name,
                node - f.first_node,
                part(false)
            );
        }
        if let Some(b) = self.bodies.iter().find(|b| b.node == node) {
            return format!("rigid body '{}' {}", b.name, part(true));
        }
        format!("node {node} component {k}")
    }

    /// The smallest filament radius (what tolerances and contact settings are relative to).
    pub fn smallest_radius(&self) -> f64 {
        self.filaments
            .iter()
            .map(|f| f.section.radius)
            .fold(f64::INFINITY, f64::min)
    }
    pub fn n_nodes(&self) -> usize {
        self.reference.len() / self.layout.per_node
    }
    /// Nodes of the filaments (the rigid bodies' nodes come after them).
    pub fn n_filament_nodes(&self) -> usize {
        self.filaments
            .last()
            .map_or(0, |f| f.first_node + f.n_nodes)
    }
    /// Appends a rigid body node; its other DOFs (if the layout has more) are zero. Its
    /// directions go into the director slots, or — for a layout with rotational DOFs — into
    /// the stored orientation (the quaternion of [D₁ D₂ D₁×D₂], θ = 0).
    pub fn add_body(&mut self, spec: BodySpec) -> Result<usize> {
        self.require_section_frames("a rigid body")?;
        if self.bodies.iter().any(|b| b.name == spec.name) {
            return Err(Error::model(format!(
                "two rigid bodies are named '{}'",
                spec.name
            )));
        }
        let n = self.n_nodes();
        let p = self.layout.per_node;
        self.reference.resize((n + 1) * p, 0.0);
        for k in 0..3 {
            self.reference[n * p + self.layout.position + k] = spec.position[k];
            for (i, &o) in self.layout.directors.iter().enumerate().take(2) {
                self.reference[n * p + o + k] = spec.directions[i][k];
            }
        }
        if let (true, Some(o)) = (self.layout.directors.len() < 2, self.layout.orientation) {
            let [d1, d2] = spec.directions;
            let e1 = d1.normalize();
            let e2 = (d2 - e1 * e1.dot(&d2)).normalize();
            let r = Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]);
            let c = crate::rotation::quaternion_of(&r);
            self.reference[n * p + o..n * p + o + 4].copy_from_slice(&c);
        }
        self.bodies.push(Body {
            name: spec.name,
            node: n,
        });
        Ok(n)
    }
    /// Node of the rigid body named `name`.
    pub fn body(&self, name: &str) -> Result<usize> {
        self.bodies
            .iter()
            .find(|b| b.name == name)
            .map(|b| b.node)
            .ok_or_else(|| {
                Error::model(format!(
                    "no rigid body named '{name}' ({} bodies; add a RigidBodies condition)",
                    self.bodies.len()
                ))
            })
    }
    pub fn n_dofs(&self) -> usize {
        self.reference.len()
    }
    pub fn filament(&self, name: &str) -> Result<(usize, &Filament)> {
        self.filaments
            .iter()
            .enumerate()
            .find(|(_, f)| f.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self
                    .filaments
                    .iter()
                    .take(20)
                    .map(|f| f.name.as_str())
                    .collect();
                Error::model(format!(
                    "no filament named '{name}' (known: {})",
                    known.join(", ")
                ))
            })
    }
    /// Global node index of a named node.
    pub fn node(&self, r: &NodeRef) -> Result<usize> {
        let (_, f) = self.filament(&r.filament)?;
        let local = match r.at {
            NodeAt::Start => 0,
            NodeAt::End => f.n_nodes - 1,
            NodeAt::Node(i) if i < f.n_nodes => i,
            NodeAt::Node(i) => {
                return Err(Error::model(format!(
                    "filament '{}' has {} nodes, node {i} does not exist",
                    f.name, f.n_nodes
                )))
            }
        };
        Ok(f.first_node + local)
    }
    /// Global index of DOF `k` of node `n`.
    pub fn dof(&self, n: usize, k: usize) -> usize {
        n * self.layout.per_node + k
    }
    /// The centroid of node `n` in the DOF vector `q`.
    pub fn position(&self, q: &[f64], n: usize) -> Vector3<f64> {
        let o = self.dof(n, self.layout.position);
        Vector3::new(q[o], q[o + 1], q[o + 2])
    }
    /// Director `i` (0-based) of node `n` in `q`, if the model has directors: read from the
    /// director DOFs, or — for a layout with rotational DOFs — the column i of the section's
    /// orientation R (`DofLayout::orientation_of`).
    pub fn director(&self, q: &[f64], n: usize, i: usize) -> Option<Vector3<f64>> {
        let Some(&off) = self.layout.directors.get(i) else {
            let p = self.layout.per_node;
            let r = self.layout.orientation_of(&q[n * p..(n + 1) * p])?;
            return (i < 3).then(|| r.column(i).into_owned());
        };
        let o = self.dof(n, off);
        Some(Vector3::new(q[o], q[o + 1], q[o + 2]))
    }
    /// Whether a node's section has a frame (directors, or an orientation).
    pub fn has_section_frames(&self) -> bool {
        self.layout.directors.len() >= 2
            || (self.layout.rotation.is_some() && self.layout.orientation.is_some())
    }
    /// The DOFs that are part of the configuration but never unknowns (the stored orientations
    /// of a layout with rotational DOFs), for every filament node.
    pub fn state_dofs(&self) -> Vec<usize> {
        let Some(o) = self.layout.orientation else {
            return Vec::new();
        };
        (0..self.n_filament_nodes())
            .flat_map(|n| (0..4).map(move |c| self.dof(n, o + c)))
            .collect()
    }
    /// The centroid of filament `f` at abscissa `s` ∈ [0, elements] (element index + local
    /// coordinate, linear between the element's end nodes) in the DOF vector `q`.
    pub fn point_at(&self, q: &[f64], f: usize, s: f64) -> Vector3<f64> {
        let set = &self.elements[f];
        let e = (s.floor().max(0.0) as usize).min(set.len() - 1);
        let nodes = set.nodes(e);
        let first = self.filaments[f].first_node;
        let xi = (s - e as f64).clamp(0.0, 1.0);
        self.position(q, first + nodes[0]) * (1.0 - xi)
            + self.position(q, first + nodes[nodes.len() - 1]) * xi
    }
    /// DOF range of filament `f`.
    pub fn dof_range(&self, f: usize) -> std::ops::Range<usize> {
        let fil = &self.filaments[f];
        let p = self.layout.per_node;
        fil.first_node * p..(fil.first_node + fil.n_nodes) * p
    }
    /// Requires a frame for every section — directors, or rotational DOFs — for what only reads
    /// the sections' orientation (probes, outputs, contact).
    pub fn require_section_frames(&self, who: &str) -> Result<()> {
        if !self.has_section_frames() {
            return Err(Error::model(format!(
                "{who} needs sections with a frame (directors or rotations); the nodes of beam model '{}' carry {}",
                self.beam,
                self.layout.describe()
            )));
        }
        Ok(())
    }
    /// Requires directors in the layout (for conditions acting on the section).
    pub fn require_directors(&self, who: &str) -> Result<()> {
        if self.layout.directors.len() < 2 {
            return Err(Error::model(format!(
                "{who} needs a beam model with two directors per node; the nodes of beam model '{}' carry {}",
                self.beam,
                self.layout.describe()
            )));
        }
        Ok(())
    }
}
