//! Load cases: the sequence of stages a run goes through. In each stage the load factor λ runs
//! from 0 to 1 in increments that the solver cuts back on failure and grows again on easy
//! convergence. Conditions read λ through [`LoadState`](crate::bc::LoadState).
//! (The initial-configuration load case of the weave issue adds its separation stages here.)

use crate::registry::PluginObject;

#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub name: String,
    /// Nominal number of increments (Δλ = 1/increments).
    pub increments: usize,
    /// Smallest increment before the stage is declared failed, as a fraction of the stage.
    pub min_increment: f64,
    /// Largest increment after growth, as a fraction of the stage.
    pub max_increment: f64,
    /// Which contact formulation the stage uses.
    pub contact: StageContact,
    /// Factor on the contact penalty at the start and at the end of the stage, interpolated
    /// geometrically in λ ((1, 1): the law's penalty). A penalty continuation: the separation
    /// of the initial configuration runs with a soft penalty (its Newton iterations then see
    /// forces of the size of the yarns' bending, not of the fibres' modulus) and the relaxation
    /// stiffens it to the final one, so that the last penetrations are small.
    pub penalty: (f64, f64),
    /// Factor on the width of the contact law's regularisation at the start and at the end of
    /// the stage, interpolated geometrically in λ ((1, 1): the law's own). The separation's
    /// reduced gaps ask the law for forces at penetrations of the size of Δg_red, where a wide
    /// smooth zone keeps Newton's tangent continuous; the final state wants a narrow one: in a
    /// quadratic zone of width g₀ the penetration is √(2 g₀ f/ε), not f/ε.
    pub regularisation: (f64, f64),
    /// Whether the contact law's friction acts in this stage (true but in a stage whose gaps
    /// and normals are constructed, not physical: the separation of the initial
    /// configuration, where the forgiven penetrations and the weave's normals push yarns
    /// along paths no friction would resist, and a Coulomb cone on those forces would anchor
    /// the yarns where the construction put them).
    pub friction: bool,
    /// Numerical stabilisation of this stage (× E r_min, as the solver's `stabilisation`) at
    /// its start and at its end, interpolated geometrically in λ (linearly when one of them is
    /// 0), instead of the solver's; None: the solver's. A drag −c (x − xₙ) on what moves in an
    /// increment holds what floats in the first increments; fading over the stage leaves its
    /// last ones nearly at rest. The schedule is a floor: after a hard increment (more Newton
    /// iterations than three times the solver's `easy_iterations`) the next one is held twice
    /// as much, tenfold after a cut-back, never more than the stage's largest value, and the
    /// raise halves after every other increment.
    pub stabilisation: Option<(f64, f64)>,
    /// Whether the stage's end is an equilibrium of its loads (a load step), not a step of a
    /// procedure: after its last increment, while the stabilisation's drag is above the force
    /// tolerance, increments at λ = 1 go on, each anchored at the one before (a
    /// pseudo-transient continuation at rest), so that the unstabilised residual meets the
    /// tolerance.
    pub ends_in_equilibrium: bool,
    /// Whether every increment is an equilibrium (a loading curve): after each converged
    /// increment of a stabilised stage, passes at the same load anchored each at the one
    /// before bring the drag below 10⁻³ of the reactions (`come_to_rest` in
    /// `solver/increment.rs`), so that the history's forces are those of equilibrium and the
    /// drag only holds what floats while Newton looks for it.
    pub increments_at_rest: bool,
    /// Largest error, × the smaller radius, of the gap the contact elements sample at a
    /// crossing of two filaments (`contact::beams::crossing_spacing`): None keeps the contact's
    /// `spacing` everywhere (the paper's elements, one per radius along the intermediate
    /// geometry). The loading of a relaxed fabric sets
    /// [`LOADING_CROSSING_SAMPLING`](crate::contact::beams::LOADING_CROSSING_SAMPLING): yarns
    /// pressed against the yarns they cross slide along them within an increment, and a
    /// crossing point that has moved between the increment's elements — which keep their
    /// material sections — is missed by up to r/8 at one element per radius.
    pub crossing_sampling: Option<f64>,
    /// Whether a detection at a converged state replaces the elements of zones that slid away
    /// from them (`ContactEngine::add_new_pairs`; needs `crossing_sampling`, whose error sets
    /// when a zone has moved). The relaxation of the initial configuration replaces them: its
    /// yarns slide into place and stop there. A loading stage does not: its crossings slide
    /// on with the load, zones replaced at an increment's converged state are found sliding
    /// again at the next pass, and near the cell's maximum compaction Newton does not bring the
    /// replaced zones — found 0.1–0.2 r deep — to equilibrium (docs/contact.md, "Known
    /// limits"). Default false.
    pub replace_moved_zones: bool,
}

/// The contact formulation of a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StageContact {
    /// The scenario's normal policy and gap reduction (e.g. weave-driven and gradual during the
    /// separation of the initial configuration).
    #[default]
    AsConfigured,
    /// Standard contact whatever the scenario says: normals from the sections' relative
    /// position, the full penalty response (the relaxation that ends the initial
    /// configuration).
    Standard,
    /// Standard normals with the scenario's gap reduction: a penetration left deep at the
    /// switch from another normal policy is removed Δg_red per increment, not in one.
    StandardNormals,
    /// Standard normals, and every penetration the stage finds is closed gradually over the
    /// stage: the elements of a pair of filaments first seen at λ₀ with deepest gap g₀ < 0 are
    /// allowed the penetration g₀ (1 − λ)/(1 − λ₀), zero at the stage's end (standard contact
    /// there).
    /// Unlike a reduction per increment from the gap at its start, the allowance is a function
    /// of λ: the contact force is continuous from one increment to the next, and a cut-back
    /// makes the increment's work smaller.
    Closing,
    /// Standard contact between the macro-filaments of one yarn only: the twist of the
    /// initial configuration, where every yarn of a column interpenetrates the others but a
    /// yarn's own macro-filaments, touching in their bundle, must stay apart as the twist winds
    /// them round each other (without contact, half a turn of the 2 × 2 × 7 cell leaves them
    /// 0.62 r into one another: `tests/twist.rs`).
    WithinYarns,
    /// No contact at all in the stage (the twist of the initial configuration: every yarn
    /// of a column interpenetrates the others anyway, and a twist, a rotation of the bundle's
    /// section growing along the yarn, makes helices of its macro-filaments that do not cross).
    Off,
}

impl Stage {
    /// A stage of `increments` equal increments that may be cut back but never grow.
    pub fn fixed(name: &str, increments: usize, contact: StageContact) -> Self {
        let inc = 1.0 / increments.max(1) as f64;
        Stage {
            name: name.into(),
            increments,
            min_increment: 1e-6,
            max_increment: inc,
            contact,
            penalty: (1.0, 1.0),
            regularisation: (1.0, 1.0),
            friction: true,
            stabilisation: None,
            ends_in_equilibrium: true,
            increments_at_rest: false,
            crossing_sampling: None,
            replace_moved_zones: false,
        }
    }
    /// Stabilisation factor of the stage's schedule at load factor `lambda` (None: the
    /// solver's).
    pub fn stabilisation_at(&self, lambda: f64) -> Option<f64> {
        self.stabilisation.map(|(a, b)| {
            if a > 0.0 && b > 0.0 {
                geometric((a, b), lambda)
            } else {
                a + (b - a) * lambda.clamp(0.0, 1.0)
            }
        })
    }
    /// Penalty factor at load factor `lambda` of the stage.
    pub fn penalty_at(&self, lambda: f64) -> f64 {
        geometric(self.penalty, lambda)
    }
    /// Regularisation factor at load factor `lambda` of the stage.
    pub fn regularisation_at(&self, lambda: f64) -> f64 {
        geometric(self.regularisation, lambda)
    }
}

/// a (b/a)^λ, λ clamped to [0, 1].
fn geometric((a, b): (f64, f64), lambda: f64) -> f64 {
    a * (b / a).powf(lambda.clamp(0.0, 1.0))
}

/// What a load case sees of the state its run starts from — the reference configuration, or
/// the finished run a scenario starts from (`start_from`, [`crate::start`]) — to place its own
/// tools and set up its own results.
pub struct LoadContext<'a> {
    pub model: &'a crate::model::Model,
    /// The start state's DOFs.
    pub q: &'a [f64],
    /// Names of every stage of the run (those of a run started from first).
    pub stages: &'a [String],
    /// Index, among the run's rigid tools, of the first one [`LoadCase::tools`] adds (they come
    /// after the scenario's own `contact.tools`).
    pub first_tool: usize,
    /// The scenario's units (for the labels of plots).
    pub units: &'a crate::scenario::Units,
}

pub trait LoadCase: PluginObject {
    fn stages(&self) -> Vec<Stage>;
    /// Rigid tools the load case places itself from the start state (the transverse
    /// compression's two planes), appended to the scenario's `contact.tools`. Default: none.
    fn tools(&self, _cx: &LoadContext) -> crate::Result<Vec<Box<dyn crate::contact::RigidTool>>> {
        Ok(Vec::new())
    }
    /// Writers of the load case's own results (a loading curve), fed every converged frame as
    /// the outputs' writers are. Default: none.
    fn writers(
        &self,
        _cx: &LoadContext,
        _dir: &std::path::Path,
    ) -> crate::Result<Vec<Box<dyn crate::output::OutputWriter>>> {
        Ok(Vec::new())
    }
    /// The files those writers write (an output writing one of them too is refused).
    fn series(&self) -> Vec<String> {
        Vec::new()
    }
}

crate::plugin_kind!(LoadCase, "load case", "load");
