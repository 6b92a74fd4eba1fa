//! The contact engine: detection at the start of each increment, contributions to residual and
//! tangent during its Newton iterations, friction history from one increment to the next.

use super::beams::{BeamDetection, Centreline};
use super::element::{ContactElement, ContactPoint, Pair, Particle};
use super::periodic::Images;
use super::{
    ContactLaw, FrictionState, GapReduction, LawScale, NoReduction, NormalDirectionPolicy,
    RigidTool, Standard,
};
use crate::bc::{LoadState, TangentSink};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::registry::{positive, ParamError, Validate};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

fn d_normal() -> Box<dyn NormalDirectionPolicy> {
    Box::new(Standard)
}
fn d_gap() -> Box<dyn GapReduction> {
    Box::new(NoReduction)
}
fn yes() -> bool {
    true
}
fn d_spacing() -> f64 {
    1.0
}
fn d_margin() -> f64 {
    0.5
}

/// `contact: (law: …, normal: …, gap: …, tools: […], …)` in a scenario.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSettings {
    /// The contact–friction law.
    pub law: Box<dyn ContactLaw>,
    /// Normal direction policy (default `Standard`).
    #[serde(default = "d_normal")]
    pub normal: Box<dyn NormalDirectionPolicy>,
    /// Gap reduction (default `NoReduction`: the full penalty response).
    #[serde(default = "d_gap")]
    pub gap: Box<dyn GapReduction>,
    /// Rigid tools.
    #[serde(default)]
    pub tools: Vec<Box<dyn RigidTool>>,
    /// Contact between filaments (default true).
    #[serde(default = "yes")]
    pub between_filaments: bool,
    /// Contact of a filament with itself where it folds back (default true).
    #[serde(default = "yes")]
    pub self_contact: bool,
    /// Spacing of contact elements, × the smaller radius (default 1).
    #[serde(default = "d_spacing")]
    pub spacing: f64,
    /// Detection distance beyond touching, × the smaller radius (default 0.5).
    #[serde(default = "d_margin")]
    pub margin: f64,
    /// Contact across the borders of a periodic cell (default true): the filaments near a
    /// border touch the images of those near the opposite one, when the topology is periodic
    /// (`Topology::periods`; `contact::periodic`). False: the cell's borders are free.
    #[serde(default = "yes")]
    pub periodic: bool,
    /// Where gaps are measured on the sections: `Extreme` (default; the contour points furthest
    /// along a normal fixed for the increment, found at every evaluation), `Closest` (between
    /// filaments, in stages with standard normals, the full law and no friction: the section of
    /// J closest to a material section of I, found at every evaluation with the normal between
    /// them; elsewhere as `Extreme`) or `Material` (the particles chosen at the detection, fixed
    /// for the increment).
    #[serde(default)]
    pub point: ContactPoint,
    /// Augmented-Lagrangian (Uzawa) passes at the end of every stage that gives the full law's
    /// response (standard or closing contact, or no gap reduction): none by default.
    #[serde(default)]
    pub augmentation: Option<Augmentation>,
    /// Detections for new contacts at the end of an increment of a stage whose contact aims
    /// at the full law (standard or closing contact, or a gap reduction that is the
    /// identity), most per increment (default 8; 0: none).
    /// An increment's elements are detected at its start, for the pairs of filaments closer
    /// than the `margin`; a pair further apart that the increment brings into contact — a
    /// yarn sliding sideways onto its neighbour in a settling fabric — has no element and
    /// would penetrate unseen until the next increment's detection finds it; and filaments
    /// that slide along each other leave their elements behind. When a section has moved
    /// more than half the margin over the increment, contacts are detected at the converged
    /// state; the zones of contact the increment's elements do not have (pairs without
    /// elements, or further than (2 + margin) r from the pair's elements) that carry a force
    /// there join them, in the relaxation the zones found deeper than their elements are
    /// replaced (`Stage::replace_moved_zones`), and Newton goes on. The other elements are kept
    /// as they are (detected again, a crossing's sampling shifts and its forces with it, and
    /// the two states can answer each other without end).
    #[serde(default = "d_new_pair_detections")]
    pub new_pair_detections: usize,
}

fn d_new_pair_detections() -> usize {
    8
}

fn d_passes() -> usize {
    10
}

/// How much deeper than an increment's elements a fresh element must be, × the stage's
/// crossing sampling error ε r, for the elements to count as stale
/// ([`ContactEngine::add_new_pairs`]): the fresh sampling and the increment's each err by up
/// to ε, so that one sampling of the same crossing may be deeper than the other by 2ε r.
pub const STALE_FACTOR: f64 = 2.0;

/// What a detection at a converged state added ([`ContactEngine::add_new_pairs`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NewContacts {
    /// Pairs whose new zones joined.
    pub joined: usize,
    /// Pairs whose zones had moved away from their elements, replaced.
    pub replaced: usize,
    /// Of the replaced zones, the one whose fresh element was deepest below the increment's
    /// elements there (the verbose log names it).
    pub most_moved: Option<MovedZone>,
}

/// A zone that slid away from its elements: its pair, where the fresh element is (a's point),
/// the gaps over the radius of the fresh element and of the deepest of the increment's elements
/// within reach of it, and that radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovedZone {
    pub pair: Pair,
    pub at: nalgebra::Vector3<f64>,
    pub fresh_gap: f64,
    pub kept_gap: f64,
    pub radius: f64,
}

impl NewContacts {
    pub fn any(&self) -> bool {
        self.joined + self.replaced > 0
    }
}

/// `augmentation: (tolerance: 0.01, passes: 10)`: at the end of a stage with the full
/// contact law, while the deepest penetration exceeds `tolerance` × the smaller radius, every
/// element's law is shifted by what it penetrates (Uzawa: λ_N ← f_N(g − s), s ← max(0, s − g))
/// and the equilibrium is solved again at the same load. The penalty then sets how fast the
/// passes converge, not how deep the final state penetrates: the forces a penalty of the
/// fibres' modulus would need, without its conditioning (Laursen, *Computational Contact and
/// Impact Mechanics*, 2002, §5.3; Wriggers, *Computational Contact Mechanics*, 2006, §6.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Augmentation {
    /// Largest penetration accepted, × the smaller radius of each element's pair.
    pub tolerance: f64,
    /// Most passes per stage (default 10).
    #[serde(default = "d_passes")]
    pub passes: usize,
}

impl Validate for ContactSettings {
    fn validate(&self) -> std::result::Result<(), ParamError> {
        positive("spacing", self.spacing)?;
        positive("margin", self.margin)?;
        if let Some(a) = &self.augmentation {
            positive("augmentation.tolerance", a.tolerance)?;
            if a.passes == 0 {
                return Err(ParamError::new("augmentation.passes", "must be at least 1"));
            }
        }
        Ok(())
    }
}

/// The contact history of a checkpoint (`ContactEngine::state`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ContactState {
    /// (key, traction, sticking) of every element that carried a force at the last step.
    pub friction: Vec<((Pair, i64), [f64; 3], bool)>,
    /// (pair, deepest gap, λ) when `StageContact::Closing` first saw the pair.
    pub closing: Option<Vec<(Pair, f64, f64)>>,
    /// ((pair, normal kind), allowed penetration depth) of a ratcheting gap reduction.
    #[serde(default)]
    pub ratchet: Vec<((Pair, i8), f64)>,
    /// (key, shift) of the augmented-Lagrangian passes.
    #[serde(default)]
    pub shifts: Vec<((Pair, i64), f64)>,
}

/// The gap reduction a stage's elements see: the closing allowance, none (standard contact) or
/// the scenario's.
fn stage_gap(closing: bool, standard: bool, settings: &ContactSettings) -> &dyn GapReduction {
    if closing {
        &Allowance
    } else if standard {
        &NoReduction
    } else {
        &*settings.gap
    }
}

/// Contact figures of a converged step (into `summary.json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ContactReport {
    pub step: usize,
    pub elements: usize,
    /// Elements carrying a normal force.
    pub active: usize,
    /// Largest penetration −g / r over all elements.
    pub max_penetration_ratio: f64,
    /// Sum of the normal forces.
    pub normal_force: f64,
    /// Sum of the magnitudes of the friction forces.
    pub friction_force: f64,
    /// Elements sticking, among the active ones.
    pub sticking: usize,
    /// Active elements with a filament's periodic image across the cell's border.
    #[serde(default)]
    pub periodic: usize,
    /// Detection time of the increment [s].
    pub detection_s: f64,
}

/// The ratchet's normal kind: ±1 for a vertical normal ±e_z (a weave-driven one), 0 for any
/// other. A pair's depth measured along one normal says nothing about its depth along another
/// (two macro-filaments side by side are 2r deep along e_z and not at all along their own
/// normal), so a pair whose policy switches normal starts afresh.
fn normal_kind(n: &nalgebra::Vector3<f64>) -> i8 {
    if n.x == 0.0 && n.y == 0.0 && n.z.abs() == 1.0 {
        n.z.signum() as i8
    } else {
        0
    }
}

/// g* = g − min(g_a, 0): the law sees only the penetration beyond the element's allowance g_a
/// (kept in `g_initial`), for `StageContact::Closing`.
#[derive(Debug, Serialize)]
struct Allowance;
impl crate::registry::PluginObject for Allowance {
    fn plugin_name(&self) -> &'static str {
        "Allowance"
    }
}
impl GapReduction for Allowance {
    fn adjusted_gap(&self, g: f64, allowance: f64, _share: f64) -> f64 {
        g - allowance.min(0.0)
    }
}

/// A contact engine's elements and their last evaluation ([`ContactEngine::set_aside`]).
pub struct Evaluated {
    elements: Vec<ContactElement>,
    pending: Vec<FrictionState>,
    touching: Vec<Vec<(u32, u8)>>,
    ratchet_pending: HashMap<(Pair, i8), f64>,
    /// The closing allowances' first sights: a detection since adds the pairs it sees first.
    closing: Option<HashMap<Pair, (f64, f64)>>,
}

pub struct ContactEngine<'s> {
    pub settings: &'s ContactSettings,
    /// Standard normals (from the sections) instead of the scenario's policy, and no gap
    /// reduction instead of the scenario's, for stages that ask for them.
    standard: bool,
    standard_gap: bool,
    /// `StageContact::Closing`: (deepest gap, λ) of each pair when the stage first saw it.
    closing: Option<HashMap<Pair, (f64, f64)>>,
    /// A ratcheting gap reduction: each pair's allowed penetration depth after its last
    /// converged increment, and the candidates of the current increment.
    ratchet: HashMap<(Pair, i8), f64>,
    ratchet_pending: HashMap<(Pair, i8), f64>,
    modulus: f64,
    pub elements: Vec<ContactElement>,
    history: HashMap<(Pair, i64), FrictionState>,
    /// Augmented-Lagrangian shifts by element key, and those before the last pass.
    shifts: HashMap<(Pair, i64), f64>,
    shifts_before: HashMap<(Pair, i64), f64>,
    pending: Vec<FrictionState>,
    /// Per filament, the elements with a particle on it (`operator::touching`).
    touching: Vec<Vec<(u32, u8)>>,
    /// The stage has no contact (`StageContact::Off`): detection finds nothing.
    off: bool,
    /// Only pairs of macro-filaments of one yarn (`StageContact::WithinYarns`).
    within_yarns: bool,
    detection_s: f64,
    /// Size of the current increment relative to its stage's nominal increment.
    pub increment_share: f64,
    /// Factor on the law's scale (its penalty) for the elements of the next detection.
    pub penalty_factor: f64,
    /// Factor on the law's regularisation width for the elements of the next detection.
    pub regularisation_factor: f64,
    /// Factor on the law's friction for the elements of the next detection (`Stage::friction`).
    pub friction_factor: f64,
    /// The stage's largest error of a crossing's sampled gap (`Stage::crossing_sampling`).
    pub crossing_sampling: Option<f64>,
    /// Whether [`Self::add_new_pairs`] replaces zones that slid away from their elements
    /// (`Stage::replace_moved_zones`).
    pub replace_moved_zones: bool,
    /// The periodic images contact sees (a periodic topology with `periodic: true`).
    images: Option<Images>,
    /// The elements are those of the last converged increment, evaluated at its state
    /// ([`Self::commit`]); any detection or evaluation since clears it.
    at_converged: bool,
}

impl<'s> ContactEngine<'s> {
    pub fn new(
        settings: &'s ContactSettings,
        modulus: f64,
        model: &Model,
        stages: &[String],
    ) -> Result<Self> {
        if !model.has_section_frames() {
            return Err(Error::model(format!(
                "contact needs sections with a frame (directors or rotations); the nodes of beam model '{}' carry {}",
                model.beam,
                model.layout.describe()
            )));
        }
        if model.elements.iter().any(|s| s.nodes_per_element() != 2) {
            return Err(Error::model("contact needs two-node elements"));
        }
        for t in &settings.tools {
            t.check(stages)?;
        }
        Ok(Self {
            settings,
            standard: false,
            standard_gap: false,
            closing: None,
            ratchet: HashMap::new(),
            ratchet_pending: HashMap::new(),
            modulus,
            elements: Vec::new(),
            history: HashMap::new(),
            shifts: HashMap::new(),
            shifts_before: HashMap::new(),
            pending: Vec::new(),
            touching: Vec::new(),
            off: false,
            within_yarns: false,
            detection_s: 0.0,
            increment_share: 1.0,
            penalty_factor: 1.0,
            regularisation_factor: 1.0,
            friction_factor: 1.0,
            crossing_sampling: None,
            replace_moved_zones: false,
            at_converged: false,
            images: if settings.periodic {
                Images::of(model)
            } else {
                None
            },
        })
    }

    /// The stage's contact formulation, from the next detection on: the scenario's normal
    /// policy or the standard normal, the scenario's gap reduction or none.
    pub fn set_stage_contact(&mut self, contact: crate::load::StageContact) {
        use crate::load::StageContact::*;
        self.off = contact == Off;
        self.standard = contact != AsConfigured;
        self.standard_gap = matches!(contact, Standard | WithinYarns);
        self.within_yarns = contact == WithinYarns;
        match (contact, &self.closing) {
            (Closing, None) => self.closing = Some(HashMap::new()),
            (Closing, Some(_)) => {}
            _ => self.closing = None,
        }
        // The multipliers of augmented passes stand for the full law's forces: a stage that
        // forgives part of the gaps starts without them.
        if !self.full_law() {
            self.shifts.clear();
        }
    }

    /// Whether the current stage's elements give the full law's response at the stage's end
    /// (standard contact, closing contact — its allowance vanishes at λ = 1 — or a scenario
    /// gap reduction that is the identity).
    pub fn full_law(&self) -> bool {
        self.closing.is_some() || self.standard_gap || self.settings.gap.identity()
    }

    /// Largest penetration −g/r over the current elements (at their last evaluation).
    pub fn max_penetration(&self) -> f64 {
        self.elements
            .iter()
            .map(|e| -e.gap / e.scale.radius)
            .fold(0.0, f64::max)
    }

    /// One Uzawa update from the converged state of the current elements: s ← max(0, s − g),
    /// so that each element carries at zero gap the force it carries now. Shifts of keys the
    /// last detection did not see are dropped (their sections have moved apart or slid).
    /// Returns the number of elements with a shift.
    pub fn augment(&mut self) -> usize {
        self.shifts_before = std::mem::take(&mut self.shifts);
        for el in &self.elements {
            let s = (el.shift - el.gap).max(0.0);
            if s > 0.0 {
                // Two elements of a pair may round to one key: the deeper one's shift.
                let e = self.shifts.entry(el.key).or_insert(0.0);
                *e = e.max(s);
            }
        }
        self.shifts.len()
    }

    /// The augmented shift of an element key: its own, or, when the sections have slid by
    /// up to a spacing since the last pass (the detection quantises the abscissa, and a key
    /// that moved by one would lose its multiplier and restart from the plain penalty), the
    /// larger of its two neighbours' along the same pair.
    fn shift_of(&self, (pair, k): (Pair, i64)) -> f64 {
        if self.shifts.is_empty() {
            return 0.0;
        }
        if let Some(&s) = self.shifts.get(&(pair, k)) {
            return s;
        }
        let near = |d: i64| self.shifts.get(&(pair, k + d)).copied().unwrap_or(0.0);
        near(-1).max(near(1))
    }

    /// Undoes the last [`ContactEngine::augment`] (its pass did not converge).
    pub fn revert_augmentation(&mut self) {
        self.shifts = std::mem::take(&mut self.shifts_before);
    }

    pub fn symmetric(&self) -> bool {
        self.settings.law.symmetric()
    }

    /// Whether the law has statuses (open/closed at a kink, stick/slip) to freeze within an
    /// increment ([`crate::contact::ContactLaw::smooth`]).
    pub fn has_statuses(&self) -> bool {
        !self.settings.law.smooth()
    }

    /// Whether the current stage looks for new contacts at the end of its increments
    /// ([`ContactSettings::new_pair_detections`]): their target gap does not depend on the
    /// state they are detected in (standard contact, or closing contact, whose allowance is a
    /// function of λ and of the pair's first sight) — not a gap reduction per increment.
    pub fn detects_new_pairs(&self) -> bool {
        !self.off && self.full_law()
    }

    /// Whether the current stage's filament elements slide (`ContactPoint::Closest`): its
    /// normals are the geometry's (standard), its gaps the full law's, and it has no friction
    /// (the sliding element carries no friction yet: docs/contact.md, "Known limits").
    pub fn slides(&self) -> bool {
        let s = self.settings;
        s.point == ContactPoint::Closest
            && (self.standard || s.normal.follows_geometry())
            && self.full_law()
            && (s.law.symmetric() || self.friction_factor == 0.0)
    }

    /// Whether [`Self::add_new_pairs`] may replace zones that slid away from their elements
    /// (the stage replaces them and samples its crossings to a known error).
    pub fn replaces_moved_zones(&self) -> bool {
        self.replace_moved_zones && self.crossing_sampling.is_some()
    }

    /// Whether an increment from `q_start` to `q` may have brought into contact a pair the
    /// detection at its start did not see: some node's centroid moved more than half the
    /// detection margin (two sections approaching each other by the margin).
    pub fn may_have_new_pairs(&self, model: &Model, q_start: &[f64], q: &[f64]) -> bool {
        let r = model.smallest_radius();
        let reach = 0.5 * self.settings.margin * r;
        (0..model.n_nodes()).any(|n| {
            (model.position(q, n) - model.position(q_start, n)).norm_squared() > reach * reach
        })
    }

    /// Contacts detected at `q` (a converged state of the current increment, which started
    /// at `q_start`) that the increment's elements do not have:
    ///
    /// * **new zones** — pairs without elements, or elements further than (2 + margin) r from
    ///   the pair's elements — join when one of their elements carries a force at `q`;
    /// * **moved zones** — in a stage that replaces them (`Stage::replace_moved_zones`) and
    ///   whose crossings are sampled to a known error ε (`Stage::crossing_sampling`), a fresh
    ///   element deeper by more than
    ///   [`STALE_FACTOR`] ε r than every element of its pair within reach: the filaments
    ///   have slid along each other within the increment and the elements no longer face
    ///   where they touch. All the pair's elements are replaced by its fresh ones (about the
    ///   stale point only, a long zone keeps a seam that the next detection finds stale).
    ///   Without a known sampling error (one element per radius) a fresh
    ///   sampling of the same crossing differs from the increment's by up to r/8 and says
    ///   nothing about the elements being stale.
    ///
    /// The joining elements' relative positions at the start (the friction slip's origin) are
    /// taken at `q_start`.
    pub fn add_new_pairs(
        &mut self,
        model: &Model,
        q: &[f64],
        q_start: &[f64],
        start: &LoadState,
        target: &LoadState,
        stages: &[String],
    ) -> NewContacts {
        let mut kept = std::mem::take(&mut self.elements);
        let pending = std::mem::take(&mut self.pending);
        let gap = stage_gap(self.closing.is_some(), self.standard_gap, self.settings);
        let (law, share) = (&*self.settings.law, self.increment_share);
        let stale = self
            .crossing_sampling
            .filter(|_| self.replaces_moved_zones())
            .map(|eps| STALE_FACTOR * eps);
        // Their gaps at `q`, which only the comparison with a fresh sampling reads.
        if stale.is_some() {
            kept.par_iter_mut().for_each(|el| {
                el.update(q, law, gap, share);
            });
        }
        // Where the increment's elements of each pair are now, and their gaps: a fresh element
        // of the pair within a contact's reach of one of them belongs to a zone already there.
        let mut known: Known = HashMap::new();
        for (i, e) in kept.iter().enumerate() {
            known
                .entry(e.pair)
                .or_default()
                .push((e.a_location(q), e.gap, i));
        }
        let margin = self.settings.margin;
        let spent = self.detection_s;
        self.detect(model, q, start, target, stages);
        let mut fresh: Vec<ContactElement> = std::mem::take(&mut self.elements);
        fresh.par_iter_mut().for_each(|el| {
            el.update(q, law, gap, share);
        });
        let Sorted {
            moved,
            loaded,
            most_moved,
        } = sort_fresh(&fresh, &known, q, stale, margin);
        // A moved zone: all the increment's elements of the pair go, and all the fresh ones of
        // the pair come. Replaced only about the stale point, a long zone (macro-filaments of
        // one yarn side by side) keeps a seam where old and fresh elements meet, which the next
        // solve presses into: the next detection finds it stale, and replacing about it moves
        // the seam back (the 2 × 2 × 7 cell's relaxation cycled so between two points of one
        // pair until its increments were cut back).
        let replaced: Vec<bool> = kept.iter().map(|e| moved.contains(&e.pair)).collect();
        let new_zones = loaded.len();
        let moved_zones = moved.len();
        // A fresh element joins if its pair's zones moved, or where no element of the
        // increment is within reach of it and it belongs to a new zone.
        fresh.retain(|e| joins(e, (&moved, &loaded), &known, q, margin));
        // The increment's elements and their friction states, side by side, less the replaced.
        let (mut kept, mut pending): (Vec<_>, Vec<_>) = kept
            .into_iter()
            .zip(pending)
            .zip(&replaced)
            .filter(|&(_, &gone)| !gone)
            .map(|(pair, _)| pair)
            .unzip();
        for el in &mut fresh {
            el.start += (el.b.position(q_start) - el.b.position(q))
                - (el.a.position(q_start) - el.a.position(q));
            pending.push(el.friction);
        }
        kept.append(&mut fresh);
        self.touching = super::operator::touching(&kept, model);
        self.elements = kept;
        self.pending = pending;
        self.detection_s += spent;
        NewContacts {
            joined: new_zones,
            replaced: moved_zones,
            most_moved,
        }
    }

    /// Builds the contact elements of the increment from `q` (the last converged state), for the
    /// increment that ends at load state `target` and starts at `start`.
    pub fn detect(
        &mut self,
        model: &Model,
        q: &[f64],
        start: &LoadState,
        target: &LoadState,
        stages: &[String],
    ) {
        let t0 = std::time::Instant::now();
        let s = self.settings;
        let mut elements = Vec::new();
        // The last increment's elements are not needed to build the new ones (their history is
        // in `history`, `closing`, `ratchet`, `shifts`): freed first, so that the superimposed
        // start's millions of elements are not held twice while the detection runs.
        self.at_converged = false;
        self.elements = Vec::new();
        self.pending = Vec::new();
        self.touching = Vec::new();
        if self.off {
            self.detection_s = t0.elapsed().as_secs_f64();
            return;
        }
        if s.between_filaments {
            elements = BeamDetection {
                model,
                q,
                policy: if self.standard { &Standard } else { &*s.normal },
                modulus: self.modulus * self.penalty_factor,
                margin: s.margin,
                spacing: s.spacing,
                self_contact: s.self_contact,
                images: self.images.as_ref(),
                within_yarns: self.within_yarns,
                crossing_sampling: self.crossing_sampling,
                sliding: self.slides(),
                crossings: self.slides() && s.law.pieces(&super::LawScale::new(1.0, 1.0)).is_some(),
            }
            .detect();
        }
        elements.append(&mut self.tool_elements(model, q, start, target, stages));
        for el in &mut elements {
            self.set_up(el);
        }
        self.allowances(&mut elements, start, target);
        self.pending = elements.iter().map(|e| e.friction).collect();
        self.touching = super::operator::touching(&elements, model);
        self.elements = elements;
        self.detection_s = t0.elapsed().as_secs_f64();
    }

    /// The tools' elements: at each contact point of every filament (the contact's `spacing`
    /// per radius along its elements) within reach of a tool where the tool will be at the end of
    /// the increment, a particle on the filament's contour facing the tool's nearest point; the
    /// slip from the tool point at the increment's start.
    fn tool_elements(
        &self,
        model: &Model,
        q: &[f64],
        start: &LoadState,
        target: &LoadState,
        stages: &[String],
    ) -> Vec<ContactElement> {
        let s = self.settings;
        let mut elements = Vec::new();
        for (ti, tool) in s.tools.iter().enumerate() {
            for f in 0..model.filaments.len() {
                let cl = Centreline { model, f, q };
                let r = model.filaments[f].section.radius;
                let reach = r * (1.0 + s.margin);
                for e in 0..cl.n_elements() {
                    let le = cl.element_length(e as f64);
                    let n = ((le / (s.spacing * r)).ceil() as usize).max(1);
                    for k in 0..n {
                        let sk = e as f64 + (k as f64 + 0.5) / n as f64;
                        let x0 = cl.position(sk);
                        // The tool where it will be at the end of the increment.
                        let Some((p, normal_out)) = tool.nearest(&x0, reach, target, stages) else {
                            continue;
                        };
                        let normal = -normal_out;
                        let a = cl.particle(sk, &normal);
                        let b = Particle {
                            constant: p,
                            support: Default::default(),
                        };
                        let gap = normal.dot(&(p - a.position(q)));
                        let pair = Pair::Tool {
                            filament: f,
                            tool: ti,
                        };
                        let key = (sk * n as f64).round() as i64;
                        // The tool point at the start of the increment, for the slip; the gap
                        // is measured against the tool where it will be.
                        let shift = tool.motion(&p, start, target, stages);
                        let start = (p - shift) - a.position(q);
                        let scale = LawScale::new(self.modulus * self.penalty_factor, r);
                        let mut el = ContactElement::new(
                            pair,
                            key,
                            a,
                            b,
                            normal,
                            le / n as f64,
                            scale,
                            start,
                        );
                        el.g_initial = gap;
                        el.gap = gap;
                        elements.push(el);
                    }
                }
            }
        }
        elements
    }

    /// An element of the next increment set up from the engine's state: the stage's factors,
    /// the augmented shift of its key and its friction history — the traction of the same
    /// (pair, abscissa) at the end of the last increment, projected on its tangent plane.
    fn set_up(&self, el: &mut ContactElement) {
        el.point = self.settings.point;
        el.scale.regularisation = self.regularisation_factor;
        el.scale.friction = self.friction_factor;
        el.shift = self.shift_of(el.key);
        if let Some(h) = self.history.get(&el.key) {
            let t = h.traction - el.normal * el.normal.dot(&h.traction);
            el.friction = FrictionState {
                traction: t,
                sticking: h.sticking,
                frozen: None,
            };
        }
    }

    /// The penetrations the elements are allowed at the end of the increment (`g_initial`): a
    /// closing stage's, from each pair's deepest penetration when first seen, and a ratcheting
    /// gap reduction's, no deeper than the pair's last converged target.
    fn allowances(
        &mut self,
        elements: &mut [ContactElement],
        start: &LoadState,
        target: &LoadState,
    ) {
        // Closing: the allowance of each element at the end of the increment, from its pair's
        // deepest penetration when first seen (per pair, not per element: an element's key
        // changes as the filaments slide, and a new key would restart from its full depth).
        if let Some(first) = &mut self.closing {
            let mut deepest: HashMap<Pair, f64> = HashMap::new();
            for el in elements.iter() {
                let d = deepest.entry(el.pair).or_insert(0.0);
                *d = d.min(el.g_initial);
            }
            for (pair, g) in deepest {
                first.entry(pair).or_insert((g, start.lambda));
            }
            for el in elements.iter_mut() {
                let (g0, l0) = first[&el.pair];
                el.g_initial = g0 * (1.0 - target.lambda).max(0.0) / (1.0 - l0).max(1e-12);
            }
        }
        // Ratchet: no pair starts deeper than its last converged target.
        self.ratchet_pending.clear();
        if self.closing.is_none() && !self.standard_gap && self.settings.gap.ratchet() {
            for el in elements.iter_mut() {
                let key = (el.pair, normal_kind(&el.normal));
                if let Some(&depth) = self.ratchet.get(&key) {
                    el.g_initial = el.g_initial.max(-depth);
                }
                let target =
                    self.settings
                        .gap
                        .adjusted_gap(0.0, el.g_initial, self.increment_share);
                let d = self.ratchet_pending.entry(key).or_insert(0.0);
                *d = d.max(target);
            }
        }
    }

    /// Node pairs the contact elements couple.
    pub fn couplings(&self, per_node: usize) -> Vec<[usize; 2]> {
        let mut v = Vec::new();
        for el in &self.elements {
            let nodes = el.nodes(per_node);
            for &a in &nodes {
                for &b in &nodes {
                    if a < b {
                        v.push([a, b]);
                    }
                }
            }
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Adds the contact forces to `r` (internal-force convention) and their derivative to the
    /// tangent.
    pub fn assemble<'t>(
        &mut self,
        q: &[f64],
        r: &mut [f64],
        mut tangent: Option<&mut (dyn TangentSink + 't)>,
    ) {
        self.at_converged = false;
        let gap = stage_gap(self.closing.is_some(), self.standard_gap, self.settings);
        let law = &*self.settings.law;
        for (el, pending) in self.elements.iter_mut().zip(self.pending.iter_mut()) {
            *pending = el.evaluate(q, law, gap, self.increment_share, r);
            if let Some(t) = tangent.as_deref_mut() {
                el.add_tangent(t, false);
            }
        }
    }

    /// Evaluates every element at q, in parallel (each element only updates itself and its
    /// [`Linearisation`](super::element::Linearisation)); the forces and within-particle blocks
    /// are then added filament by filament ([`ContactEngine::on_filament`]) and the blocks
    /// between filaments applied by [`ContactEngine::cross_coupling`], never assembled.
    pub fn evaluate_all(&mut self, q: &[f64]) {
        use rayon::prelude::*;
        self.at_converged = false;
        let gap = stage_gap(self.closing.is_some(), self.standard_gap, self.settings);
        let law = &*self.settings.law;
        let share = self.increment_share;
        self.elements
            .par_iter_mut()
            .zip(self.pending.par_iter_mut())
            .with_min_len(256)
            .for_each(|(el, pending)| *pending = el.update(q, law, gap, share));
    }

    /// The element particles on filament `f` (element, side: 0 for b, 1 for a), in order.
    pub fn on_filament(&self, f: usize) -> impl Iterator<Item = (&ContactElement, usize)> {
        self.touching
            .get(f)
            .into_iter()
            .flatten()
            .map(|&(e, s)| (&self.elements[e as usize], s as usize))
    }

    /// The contact couplings between filaments of the last evaluation, as an operator over the
    /// free DOFs (`ranges`: each filament's free indices, `dofs` its global ones).
    pub fn cross_coupling<'a>(
        &'a self,
        free_of: &'a [usize],
        free: &'a [usize],
        ranges: &'a [std::ops::Range<usize>],
        dofs: &'a [std::ops::Range<usize>],
    ) -> super::operator::CrossCoupling<'a> {
        super::operator::CrossCoupling {
            elements: &self.elements,
            touching: &self.touching,
            free_of,
            free,
            ranges,
            dofs,
            compact: super::operator::CrossCoupling::compact(&self.elements),
        }
    }

    /// Freezes every element's stick/slip status (and, for a law with a kink at contact, its
    /// open/closed status) at its last evaluation, for the rest of the increment (against
    /// cycling of the status between Newton iterations).
    pub fn freeze(&mut self) {
        // A C¹ normal law has no open/closed status to freeze.
        let contact = !self.settings.law.normal_smooth();
        for el in &mut self.elements {
            el.friction.frozen = Some(el.sticking);
            if contact {
                el.frozen_active = Some(el.normal_force > 0.0);
            }
        }
    }

    /// Re-freezes the elements whose frozen status the current state contradicts with the
    /// status the law would give them (one step of an active-set iteration).
    pub fn refreeze(&mut self) {
        for el in &mut self.elements {
            if el.status_violation > 0.0 {
                el.frozen_active = el.frozen_active.map(|a| !a);
            }
            if el.violation > 0.0 {
                el.friction.frozen = el.friction.frozen.map(|s| !s);
            }
        }
    }

    /// Lets the laws choose stick or slip again.
    pub fn unfreeze(&mut self) {
        for el in &mut self.elements {
            el.friction.frozen = None;
            el.frozen_active = None;
        }
    }

    /// Largest violations of frozen statuses: (friction, × μ f_N; contact, × radius).
    pub fn frozen_violation(&self) -> (f64, f64) {
        let friction = self
            .elements
            .iter()
            .filter(|e| e.normal_force > 0.0)
            .map(|e| e.violation)
            .fold(0.0, f64::max);
        let status = self
            .elements
            .iter()
            .map(|e| e.status_violation)
            .fold(0.0, f64::max);
        (friction, status)
    }

    /// The increment's elements with their last evaluation, set aside for a detection that
    /// rebuilds them ([`Self::detect`] frees them first anyway), to put back when the trial
    /// solve from the state they were evaluated at is dropped (`Evaluated`). Moved, not
    /// copied: the paper's cell has millions of elements of ≈ 500 B.
    pub fn set_aside(&mut self) -> Evaluated {
        self.at_converged = false;
        Evaluated {
            elements: std::mem::take(&mut self.elements),
            pending: std::mem::take(&mut self.pending),
            touching: std::mem::take(&mut self.touching),
            ratchet_pending: self.ratchet_pending.clone(),
            closing: self.closing.clone(),
        }
    }
    /// Puts back what [`set_aside`](Self::set_aside) kept: the engine is as it was then.
    pub fn put_back(&mut self, kept: Evaluated) {
        self.at_converged = false;
        self.elements = kept.elements;
        self.pending = kept.pending;
        self.touching = kept.touching;
        self.ratchet_pending = kept.ratchet_pending;
        self.closing = kept.closing;
    }

    /// The increment converged: its friction states become the history.
    pub fn commit(&mut self) {
        self.at_converged = true;
        self.ratchet = std::mem::take(&mut self.ratchet_pending);
        for (el, st) in self.elements.iter().zip(&self.pending) {
            if el.normal_force > 0.0 {
                self.history.insert(el.key, *st);
            } else {
                self.history.remove(&el.key);
            }
        }
    }

    /// Whether the elements are the last converged increment's, evaluated at its state (they
    /// are what a run's last frame shows: [`Self::show_converged`]).
    pub fn at_converged(&self) -> bool {
        self.at_converged
    }

    /// The deepest penetration [× the smaller radius] a detection at `q` (at `ls`) finds — an
    /// independent check of the elements', which keep the particles their increment's start
    /// chose: where filaments slide along each other those particles no longer face where
    /// they touch, and a detection at the converged state can find pairs deeper than any
    /// element says (the plain weave ends with 0.67 % r by its elements, 51 % r by a
    /// detection at its end). The engine is left as it was; while the detection runs the
    /// elements are held twice (at the paper's cell's superimposed start, 1.8 GB more).
    pub fn detected_penetration(
        &mut self,
        model: &Model,
        q: &[f64],
        ls: &LoadState,
        stages: &[String],
    ) -> f64 {
        let kept = (
            std::mem::take(&mut self.elements),
            std::mem::take(&mut self.pending),
            std::mem::take(&mut self.touching),
            self.ratchet_pending.clone(),
            self.closing.clone(),
            self.at_converged,
            self.detection_s,
        );
        self.detect(model, q, ls, ls, stages);
        let deepest = self.max_penetration();
        (
            self.elements,
            self.pending,
            self.touching,
            self.ratchet_pending,
            self.closing,
            self.at_converged,
            self.detection_s,
        ) = kept;
        deepest
    }

    /// What a run's last frame shows at its last converged state `q` (at `ls`), and the
    /// deepest penetration a detection there finds ([`Self::detected_penetration`]). After a
    /// converged increment: its elements. After a run that stopped inside an increment
    /// (interrupted, failed, or a settling increment or augmented pass that ended its stage
    /// without converging): the contact detected again at `q` — the stopped increment's own
    /// elements include some it added at iterates it did not keep (`add_new_pairs`), whose
    /// particles were chosen at another state. The converged increment's elements are not
    /// kept once the next increment detects its own: a copy would double the contact's memory
    /// (1.7 GB at the separation's start of the paper's cell). The history (friction, closing,
    /// ratchet) is not changed.
    pub fn show_converged(
        &mut self,
        model: &Model,
        q: &[f64],
        ls: &LoadState,
        stages: &[String],
    ) -> f64 {
        if self.at_converged {
            return self.detected_penetration(model, q, ls, stages);
        }
        let history = (self.ratchet_pending.clone(), self.closing.clone());
        self.detect(model, q, ls, ls, stages);
        self.evaluate_all(q);
        (self.ratchet_pending, self.closing) = history;
        self.max_penetration()
    }

    /// The history a checkpoint keeps: the friction states, the closing allowances and the
    /// ratchet depths, sorted by key (a `HashMap`'s order is not reproducible).
    pub fn state(&self) -> ContactState {
        let mut friction: Vec<_> = self
            .history
            .iter()
            .map(|(k, h)| (*k, [h.traction.x, h.traction.y, h.traction.z], h.sticking))
            .collect();
        friction.sort_by_key(|e| e.0);
        let closing = self.closing.as_ref().map(|m| {
            let mut v: Vec<_> = m.iter().map(|(p, &(g, l))| (*p, g, l)).collect();
            v.sort_by_key(|e| e.0);
            v
        });
        let mut ratchet: Vec<((Pair, i8), f64)> =
            self.ratchet.iter().map(|(p, &d)| (*p, d)).collect();
        ratchet.sort_by_key(|e| e.0);
        let mut shifts: Vec<((Pair, i64), f64)> =
            self.shifts.iter().map(|(k, &s)| (*k, s)).collect();
        shifts.sort_by_key(|e| e.0);
        ContactState {
            friction,
            closing,
            ratchet,
            shifts,
        }
    }

    /// Restores a checkpoint's [`ContactEngine::state`].
    pub fn restore(&mut self, s: &ContactState) {
        self.history = s
            .friction
            .iter()
            .map(|&(k, t, sticking)| {
                (
                    k,
                    FrictionState {
                        traction: nalgebra::Vector3::from(t),
                        sticking,
                        frozen: None,
                    },
                )
            })
            .collect();
        self.closing = s
            .closing
            .as_ref()
            .map(|v| v.iter().map(|&(k, g, l)| (k, (g, l))).collect());
        self.ratchet = s.ratchet.iter().copied().collect();
        self.shifts = s.shifts.iter().copied().collect();
    }

    pub fn report(&self, step: usize) -> ContactReport {
        let mut rep = ContactReport {
            step,
            elements: self.elements.len(),
            detection_s: self.detection_s,
            max_penetration_ratio: self.max_penetration(),
            ..Default::default()
        };
        for el in &self.elements {
            if el.normal_force > 0.0 {
                rep.active += 1;
                rep.normal_force += el.normal_force;
                rep.friction_force += el.friction_force.norm();
                if el.sticking {
                    rep.sticking += 1;
                }
                if matches!(el.pair, Pair::Filaments { image, .. } if image != 0) {
                    rep.periodic += 1;
                }
            }
        }
        rep
    }
}

/// Where the increment's elements of each pair are (the location on side a, the gap, the index).
type Known = HashMap<Pair, Vec<(nalgebra::Vector3<f64>, f64, usize)>>;

/// A contact's reach about an element: a fresh element within it of one of its pair's
/// elements belongs to the same zone.
fn reach(e: &ContactElement, margin: f64) -> f64 {
    (2.0 + margin) * e.scale.radius
}

/// What a fresh detection found against the increment's elements (`known`).
struct Sorted {
    /// The pairs whose zones moved: all their elements are replaced.
    moved: std::collections::HashSet<Pair>,
    /// The loaded points of the fresh elements of new zones, by pair.
    loaded: HashMap<Pair, Vec<nalgebra::Vector3<f64>>>,
    /// The zone that moved most.
    most_moved: Option<MovedZone>,
}

/// Each fresh element: of a new zone (no element of its pair within reach), of a moved zone
/// (deeper than every element of its pair within reach by more than the stale threshold `stale`
/// × r: those elements are replaced), or of a zone the increment has.
fn sort_fresh(
    fresh: &[ContactElement],
    known: &Known,
    q: &[f64],
    stale: Option<f64>,
    margin: f64,
) -> Sorted {
    let mut moved: std::collections::HashSet<Pair> = Default::default();
    let mut loaded: HashMap<Pair, Vec<nalgebra::Vector3<f64>>> = HashMap::new();
    let mut most_moved = None;
    for e in fresh {
        let x = e.a_location(q);
        // The deepest gap of the pair's elements within reach, if any is.
        let deepest_kept = known.get(&e.pair).and_then(|at| {
            at.iter()
                .filter(|(y, _, _)| (x - y).norm_squared() <= reach(e, margin).powi(2))
                .map(|n| n.1)
                .reduce(f64::min)
        });
        let Some(deepest_kept) = deepest_kept else {
            if e.normal_force > 0.0 {
                loaded.entry(e.pair).or_default().push(x);
            }
            continue;
        };
        let Some(t) = stale.filter(|_| matches!(e.pair, Pair::Filaments { .. })) else {
            continue;
        };
        if e.normal_force > 0.0 && e.gap < deepest_kept - t * e.scale.radius {
            moved.insert(e.pair);
            let zone = MovedZone {
                pair: e.pair,
                at: x,
                fresh_gap: e.gap / e.scale.radius,
                kept_gap: deepest_kept / e.scale.radius,
                radius: e.scale.radius,
            };
            if most_moved.is_none_or(|m: MovedZone| {
                zone.kept_gap - zone.fresh_gap > m.kept_gap - m.fresh_gap
            }) {
                most_moved = Some(zone);
            }
        }
    }
    Sorted {
        moved,
        loaded,
        most_moved,
    }
}

/// Whether a fresh element joins the increment's: its pair's zones moved, or no element of the
/// increment is within reach of it and it belongs to a new zone (within twice the reach of one
/// of the new zones' loaded points).
fn joins(
    e: &ContactElement,
    (moved, loaded): (
        &std::collections::HashSet<Pair>,
        &HashMap<Pair, Vec<nalgebra::Vector3<f64>>>,
    ),
    known: &Known,
    q: &[f64],
    margin: f64,
) -> bool {
    if moved.contains(&e.pair) {
        return true;
    }
    let x = e.a_location(q);
    let clear = known.get(&e.pair).is_none_or(|at| {
        at.iter()
            .all(|&(y, ..)| (x - y).norm_squared() > reach(e, margin).powi(2))
    });
    let d = 2.0 * reach(e, margin);
    clear
        && loaded
            .get(&e.pair)
            .is_some_and(|at| at.iter().any(|y| (x - y).norm_squared() <= d * d))
}
