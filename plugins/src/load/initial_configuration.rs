//! The load case of the paper's initial configuration (§3–4.2): optionally a stage in which the
//! yarns are twisted (by conditions that name the stage "twist"), then `separation_steps`
//! equal increments of the separation — contact with the scenario's policies, normally the
//! weave-driven normal (eq. 10) and the gradual gap reduction (eq. 11), each increment removing
//! at most Δg_red of every penetration — then a stiffening of the penalty to the law's own
//! with those policies still on, and a relaxation with standard contact to static equilibrium.

use tela_core::load::StageContact;
use tela_core::prelude::*;

fn twenty() -> usize {
    20
}
fn thirty() -> usize {
    30
}
fn d_stiffening() -> usize {
    10
}
fn d_soft() -> f64 {
    5e-4
}
fn d_separated() -> f64 {
    5e-3
}
fn d_sep_stab() -> (f64, f64) {
    (1e-4, 1e-5)
}
fn d_twist_stab() -> (f64, f64) {
    (1e-3, 1e-3)
}
fn d_stab() -> (f64, f64) {
    (1e-4, 1e-6)
}
fn d_narrow() -> f64 {
    0.02
}

/// Initial configuration from the weave pattern: [twist], separation in equal steps with the
/// scenario's contact policies, [stiffening of the penalty with them], relaxation with standard
/// contact. Every default is the
/// recommended procedure (the one every weave scenario of the repository converges with); a
/// scenario gives the numbers of steps, and changes the rest only to study the procedure.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct InitialConfiguration {
    /// Increments of the twist stage "twist" (0: no twist stage), which runs with standard
    /// contact between the macro-filaments of each yarn only (every yarn of a column
    /// interpenetrates the others at that point; without contact in the bundle the turned ends
    /// press a yarn's macro-filaments into one another), frictionless; conditions that twist
    /// the yarns name it in their `stage` field.
    #[serde(default)]
    pub twist_steps: usize,
    /// Increments of the separation stage "separation" (20 in the paper); each reduces every
    /// penetration by at most the gap reduction's Δg_red.
    #[serde(default = "twenty")]
    pub separation_steps: usize,
    /// Increments of the stiffening stage "stiffening" between the separation and the
    /// relaxation (0: none): the weave's normals and gap reduction kept, the penalty raised
    /// from `separation_penalty_end` to the law's own, so that what the soft penalty let
    /// binders press into the columns is pushed out along the weave's normals before the
    /// switch to standard normals, which cannot tell the side of a pair penetrated deeper
    /// than its radii.
    #[serde(default = "d_stiffening")]
    pub stiffening_steps: usize,
    /// Increments of the relaxation stage "relaxation", with standard contact.
    #[serde(default = "thirty")]
    pub relaxation_steps: usize,
    /// Factor (≤ 1) on the contact law's penalty at the start of the separation (and in the
    /// twist). A soft penalty keeps the separation's contact forces of the size of the yarns'
    /// bending forces (with ε = E the first iteration of a step would push the
    /// macro-filaments with line loads of E·Δg_red); the law's penalty sets the final
    /// penetrations. Default 5·10⁻⁴ (with the recommended law `Relative(2e-2)`: 10⁻⁵ E).
    #[serde(default = "d_soft")]
    pub separation_penalty: f64,
    /// Factor on the law's penalty at the end of the separation, reached geometrically from
    /// `separation_penalty`; the stiffening (the relaxation, without one) stiffens it on to the
    /// law's own. A deep
    /// penetration is removed by at most Δg_red per increment, and by less when the contact
    /// force that reduction takes, at most ε·Δg_red per unit length, does not overcome the
    /// yarns' bending and tension: the late separation, where binders wrap tightly round the
    /// columns, needs a stiffer penalty than the start from superimposed yarns can converge
    /// with. Default 5·10⁻³.
    #[serde(default = "d_separated")]
    pub separation_penalty_end: f64,
    /// How the relaxation treats the penetrations it finds at the switch to standard normals
    /// ([`Relaxation`]; default `Closing`).
    #[serde(default)]
    pub relaxation: Relaxation,
    /// Numerical stabilisation of the twist, at its start and its end (× E r_min, as
    /// `separation_stabilisation`). Inside a twisted yarn of frictionless macro-filaments
    /// drawn in to their lengths nothing but the yarn's small tension holds an outer
    /// macro-filament against its bundle, and its torsion (divided by N_f) nothing holds a
    /// section's spin: the tangent has modes far softer than the bundle's, along which a
    /// correction moves an outer macro-filament by millimetres (1.4 mm, 13 r, measured in the
    /// paper's twist) and the bounded step is a per cent of it.
    /// The twist is a step of the procedure, not an equilibrium (the separation goes on from
    /// it): anchored at the increment's first guess (the helices drawn in), a drag of 10⁻³
    /// keeps those modes where the guess put them. The paper's twist on a 2 × 2 cell of its
    /// 20 mm yarns with 25 macro-filaments each: 172 Newton iterations at (10⁻³, 10⁻³), 476 at
    /// the separation's schedule (docs/PERFORMANCE.md). Default (10⁻³, 10⁻³).
    #[serde(default = "d_twist_stab")]
    pub twist_stabilisation: (f64, f64),
    /// Numerical stabilisation of the separation, at its start and its end
    /// (× E r_min, as `Newton(stabilisation)`; geometric in between): yarns held only by
    /// contacts that open and close float; −c (x − xₙ) holds them within an increment. At
    /// convergence it is a drag on what moved in the increment: held at 10⁻⁴ all along it
    /// slows the separation down and the 2 × 2 cell with 7 macro-filaments per yarn ends with
    /// 2.7 % r of penetration (1.0 % without it), while the 8 × 8 cell with 7 per yarn stalls
    /// in its first increment without it; held at 10⁻⁴ the 8 × 8 one-filament cell ends with 2
    /// of its 1108 crossings out of order. Default (10⁻⁴, 10⁻⁵). The schedule is a floor
    /// that the increments' difficulty raises ([`tela_core::load::Stage::stabilisation`]): the paper's cell,
    /// which needs 52–59 Newton iterations per late increment at the scheduled value and
    /// 5–12 at 10⁻⁴, is held more where it needs it.
    #[serde(default = "d_sep_stab")]
    pub separation_stabilisation: (f64, f64),
    /// Numerical stabilisation of the relaxation, at its start and its end (× E r_min): after
    /// the switch to standard normals yarns resting on one another at zero gap have no contact
    /// stiffness and float; −c (x − xₙ) holds them within an increment, and its fading leaves
    /// the last increments less dragged. Default (10⁻⁴, 10⁻⁶); fading to 10⁻⁷ the 8 × 8 cell's
    /// last relaxation increments do not converge. The relaxation's end is an equilibrium
    /// ([`tela_core::load::Stage::ends_in_equilibrium`]): when its drag is above 10⁻³ of the reactions it
    /// settles at λ = 1 (`final_drag_ratio` in summary.json says how far from rest it ends).
    #[serde(default = "d_stab")]
    pub relaxation_stabilisation: (f64, f64),
    /// Factor (≤ 1) on the width of the contact law's regularisation at the end of the
    /// relaxation, reached geometrically from 1 at its start. The separation's reduced gaps
    /// need a wide smooth zone; in the final state a penetration in the quadratic zone of
    /// width g₀ is √(2 g₀ f/ε) — ×10 on ε divides it by 3.2 only, ÷10 on g₀ by nearly 10 once
    /// f/ε < g₀. Default 0.02 (with the recommended law's g₀ = 0.5 r: 0.01 r at the end).
    #[serde(default = "d_narrow")]
    pub relaxation_regularisation: f64,
}

/// The contact formulation of the relaxation, after the separation's weave-driven normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Relaxation {
    /// Close the penetrations the relaxation finds gradually over the whole relaxation
    /// (`StageContact::Closing`, default): the elements of a pair of filaments whose deepest
    /// penetration was g₀ when the stage first saw it at λ₀ are allowed g₀ (1 − λ)/(1 − λ₀),
    /// zero at its end. The allowance is a function of λ and the force continuous from one
    /// increment to the next.
    #[default]
    Closing,
    /// Keep the scenario's gap reduction, with standard normals (`StageContact::StandardNormals`):
    /// each increment removes at most Δg_red of a penetration left at the switch. The force on
    /// a deep penetration restarts at ε·Δg_red at every increment, so smaller increments do not
    /// make the steps smaller.
    Gradual,
    /// Standard contact at once (`StageContact::Standard`): the first increment removes every
    /// penetration left at the switch.
    Standard,
}

impl Validate for InitialConfiguration {
    fn validate(&self) -> Result<(), ParamError> {
        if self.separation_steps == 0 {
            return Err(ParamError::new("separation_steps", "must be at least 1"));
        }
        if self.relaxation_steps == 0 {
            return Err(ParamError::new("relaxation_steps", "must be at least 1"));
        }
        for (field, (a, b)) in [
            ("twist_stabilisation", self.twist_stabilisation),
            ("separation_stabilisation", self.separation_stabilisation),
            ("relaxation_stabilisation", self.relaxation_stabilisation),
        ] {
            non_negative(field, a)?;
            non_negative(field, b)?;
        }
        for (field, v) in [
            ("separation_penalty", self.separation_penalty),
            ("separation_penalty_end", self.separation_penalty_end),
            ("relaxation_regularisation", self.relaxation_regularisation),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(ParamError::new(
                    field,
                    format!("must be in (0, 1], got {v}"),
                ));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, InitialConfiguration);

impl LoadCase for InitialConfiguration {
    fn stages(&self) -> Vec<Stage> {
        let soft = self.separation_penalty;
        let separated = self.separation_penalty_end;
        let with = |mut s: Stage, penalty: (f64, f64), stabilisation| {
            s.penalty = penalty;
            s.stabilisation = Some(stabilisation);
            // Steps of a procedure: only the relaxation's end is an equilibrium.
            s.ends_in_equilibrium = false;
            s
        };
        let mut v = Vec::new();
        if self.twist_steps > 0 {
            let mut twist = with(
                Stage::fixed("twist", self.twist_steps, StageContact::WithinYarns),
                (soft, soft),
                self.twist_stabilisation,
            );
            twist.friction = false;
            v.push(twist);
        }
        let mut separation = with(
            Stage::fixed(
                "separation",
                self.separation_steps,
                StageContact::AsConfigured,
            ),
            (soft, separated),
            self.separation_stabilisation,
        );
        // Its gaps are forgiven and its normals the weave's: friction on those forces would
        // anchor the yarns where the construction puts them. Friction acts from the
        // stiffening on, when the gaps are whole.
        separation.friction = false;
        v.push(separation);
        let mut from = separated;
        if self.stiffening_steps > 0 {
            v.push(with(
                Stage::fixed(
                    "stiffening",
                    self.stiffening_steps,
                    StageContact::AsConfigured,
                ),
                (separated, 1.0),
                self.separation_stabilisation,
            ));
            from = 1.0;
        }
        let mut relaxation = with(
            Stage::fixed(
                "relaxation",
                self.relaxation_steps,
                match self.relaxation {
                    Relaxation::Closing => StageContact::Closing,
                    Relaxation::Gradual => StageContact::StandardNormals,
                    Relaxation::Standard => StageContact::Standard,
                },
            ),
            (from, 1.0),
            self.relaxation_stabilisation,
        );
        relaxation.regularisation = (1.0, self.relaxation_regularisation);
        relaxation.ends_in_equilibrium = true;
        // The relaxation's yarns slide along those they cross as the loading stages' do: at
        // one element per radius a right-angle crossing has a single element, whose standard
        // normal, fixed for the increment, tilts as the filaments slide and pushes them on
        // (docs/contact.md, "Crossings").
        // Filaments that slide into place within an increment leave their elements behind:
        // the zones that moved are detected again at its end (settling increments slide
        // filaments by 1–2 r).
        relaxation.crossing_sampling = Some(tela_core::contact::beams::LOADING_CROSSING_SAMPLING);
        relaxation.replace_moved_zones = true;
        v.push(relaxation);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(text: &str) -> InitialConfiguration {
        ron::from_str(text).unwrap()
    }

    /// The stages and their continuations: the separation's penalty from `separation_penalty`
    /// to its end value, the relaxation's from there to the law's (without a stiffening), and
    /// the regularisation narrowed only in the relaxation, geometrically from 1.
    #[test]
    fn stages_carry_the_penalty_and_regularisation_continuations() {
        let c = case(
            "(separation_steps: 40, stiffening_steps: 0, relaxation_steps: 30, \
             separation_penalty: 0.0005, separation_penalty_end: 0.005, \
             relaxation_regularisation: 0.04)",
        );
        c.validate().unwrap();
        let s = c.stages();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].name.as_str(), s[0].increments), ("separation", 40));
        assert_eq!(s[0].penalty, (0.0005, 0.005));
        assert_eq!(s[0].regularisation, (1.0, 1.0));
        assert_eq!((s[1].name.as_str(), s[1].increments), ("relaxation", 30));
        assert_eq!(s[1].penalty, (0.005, 1.0));
        assert_eq!(s[1].regularisation, (1.0, 0.04));
        assert!((s[1].regularisation_at(0.5) - 0.2).abs() < 1e-15);
        assert_eq!(s[1].regularisation_at(1.0), 0.04);
        // The defaults: the recommended procedure, stabilised in every stage; the stiffening
        // takes the penalty to the law's with the separation's contact, the relaxation keeps
        // it, and only the relaxation's end is an equilibrium.
        let plain = case("()").stages();
        let names: Vec<&str> = plain.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["separation", "stiffening", "relaxation"]);
        assert_eq!(plain[0].penalty, (5e-4, 5e-3));
        assert_eq!(
            (plain[1].increments, plain[1].penalty, plain[1].contact),
            (10, (5e-3, 1.0), StageContact::AsConfigured)
        );
        assert_eq!(plain[2].penalty, (1.0, 1.0));
        assert_eq!(plain[2].regularisation, (1.0, 0.02));
        assert_eq!(plain[2].contact, StageContact::Closing);
        assert_eq!(plain[0].stabilisation, Some((1e-4, 1e-5)));
        assert_eq!(plain[1].stabilisation, Some((1e-4, 1e-5)));
        assert_eq!(plain[2].stabilisation, Some((1e-4, 1e-6)));
        let ends: Vec<bool> = plain.iter().map(|s| s.ends_in_equilibrium).collect();
        assert_eq!(ends, [false, false, true]);
        // Friction from the stiffening on: the separation's gaps are forgiven.
        let friction: Vec<bool> = plain.iter().map(|s| s.friction).collect();
        assert_eq!(friction, [false, true, true]);
        // The twist: contact within the yarns, frictionless, the separation's soft penalty and
        // its own stabilisation.
        let twisted = case("(twist_steps: 16)").stages();
        assert_eq!(
            (
                twisted[0].name.as_str(),
                twisted[0].increments,
                twisted[0].contact
            ),
            ("twist", 16, StageContact::WithinYarns)
        );
        assert_eq!(twisted[0].penalty, (5e-4, 5e-4));
        assert_eq!(twisted[0].stabilisation, Some((1e-3, 1e-3)));
        assert!(!twisted[0].friction && !twisted[0].ends_in_equilibrium);
        assert_eq!(twisted[1].stabilisation, Some((1e-4, 1e-5)));
        for (bad, field) in [
            (
                "(relaxation_regularisation: 0.0)",
                "relaxation_regularisation",
            ),
            (
                "(relaxation_regularisation: 2.0)",
                "relaxation_regularisation",
            ),
            ("(separation_penalty_end: 0.0)", "separation_penalty_end"),
            ("(twist_stabilisation: (-1.0, 1e-3))", "twist_stabilisation"),
            (
                "(relaxation_stabilisation: (1e-4, -1.0))",
                "relaxation_stabilisation",
            ),
        ] {
            let e = case(bad).validate().unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
        }
    }
}
