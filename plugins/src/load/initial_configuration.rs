//! The load case of the paper's initial configuration (§3–4.2): optionally a stage in which the
//! yarns are twisted (by conditions that name the stage "twist"), then `separation_steps`
//! equal increments of the separation — contact with the scenario's policies, normally the
//! weave-driven normal (eq. 10) and the gradual gap reduction (eq. 11), each increment removing
//! at most Δg_red of every penetration — then a relaxation with standard contact to static
//! equilibrium.

use tela_core::load::StageContact;
use tela_core::prelude::*;

fn twenty() -> usize {
    20
}
fn three() -> usize {
    3
}

/// Initial configuration from the weave pattern: [twist], separation in equal steps with the
/// scenario's contact policies, relaxation with standard contact.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct InitialConfiguration {
    /// Increments of the twist stage "twist" (0: no twist stage), which runs without contact
    /// (every yarn of a column interpenetrates the others at that point, and the twist makes
    /// helices of a yarn's macro-filaments that do not cross); conditions that twist the
    /// yarns name it in their `stage` field.
    #[serde(default)]
    pub twist_steps: usize,
    /// Increments of the separation stage "separation" (20 in the paper); each reduces every
    /// penetration by at most the gap reduction's Δg_red.
    #[serde(default = "twenty")]
    pub separation_steps: usize,
    /// Increments of the relaxation stage "relaxation", with standard contact.
    #[serde(default = "three")]
    pub relaxation_steps: usize,
    /// Factor (≤ 1) on the contact law's penalty during the twist and the separation; the
    /// relaxation stiffens it back geometrically to the law's own. A soft penalty keeps the
    /// separation's contact forces of the size of the yarns' bending forces (with ε = E the
    /// first iteration of a step would push the macro-filaments with line loads of E·Δg_red);
    /// the law's penalty sets the final penetrations.
    #[serde(default = "one")]
    pub separation_penalty: f64,
    /// Factor on the law's penalty at the end of the separation (default: `separation_penalty`,
    /// constant), reached geometrically from `separation_penalty`. A deep penetration is removed
    /// by at most Δg_red per increment, and by less when the contact force that reduction takes,
    /// at most ε·Δg_red per unit length, does not overcome the yarns' bending and tension: the
    /// late separation, where binders wrap tightly round the columns, needs a stiffer penalty
    /// than the start from superimposed yarns can converge with.
    #[serde(default)]
    pub separation_penalty_end: Option<f64>,
    /// Keep the scenario's gap reduction in the relaxation (with standard normals). At the
    /// switch, pairs beside a crossing's edge that the weave-driven normal measured along e_z
    /// (and could not separate: the binder wraps round the column there) are measured along
    /// their own normal, some still penetrating; with the reduction each relaxation increment
    /// removes at most Δg_red of it instead of asking the first one to remove all at once.
    /// Penetrations shallower than Δg_red see the full law, so the end state is standard
    /// contact's equilibrium once the relaxation has removed them (the report checks it).
    #[serde(default)]
    pub gradual_relaxation: bool,
    /// Close the penetrations the relaxation finds gradually over the whole relaxation instead
    /// (`StageContact::Closing`): the elements of a pair of filaments whose deepest
    /// penetration was g₀ when the stage first saw it at λ₀ are allowed g₀ (1 − λ)/(1 − λ₀),
    /// zero at its end. With the reduction per increment
    /// (`gradual_relaxation`) the force on a deep penetration restarts at ε·Δg_red at every
    /// increment whatever it was at the last one's equilibrium, so that smaller increments do
    /// not make the steps smaller; the allowance is a function of λ and the force continuous.
    #[serde(default)]
    pub closing_relaxation: bool,
    /// Numerical stabilisation of the relaxation (× E r_min; the solver's `stabilisation` for
    /// the other stages): after the switch to standard normals, yarns resting on one another
    /// at zero gap have no contact stiffness and float; −c (x − xₙ) holds them within an
    /// increment and vanishes as the relaxation comes to rest (`final_stabilisation_force` in
    /// summary.json says how far).
    #[serde(default)]
    pub relaxation_stabilisation: Option<f64>,
    /// Factor (≤ 1) on the width of the contact law's regularisation at the end of the
    /// relaxation, reached geometrically from 1 at its start (default: 1, the law's width all
    /// along). The separation's reduced gaps need a wide smooth zone; in the final state a
    /// penetration in the quadratic zone of width g₀ is √(2 g₀ f/ε) — ×10 on ε divides it by
    /// 3.2 only, ÷10 on g₀ by nearly 10 once f/ε < g₀.
    #[serde(default)]
    pub relaxation_regularisation: Option<f64>,
}

fn one() -> f64 {
    1.0
}

impl Validate for InitialConfiguration {
    fn validate(&self) -> Result<(), ParamError> {
        if self.separation_steps == 0 {
            return Err(ParamError::new("separation_steps", "must be at least 1"));
        }
        if self.relaxation_steps == 0 {
            return Err(ParamError::new("relaxation_steps", "must be at least 1"));
        }
        if self.gradual_relaxation && self.closing_relaxation {
            return Err(ParamError::new(
                "closing_relaxation",
                "choose one of gradual_relaxation and closing_relaxation",
            ));
        }
        if let Some(c) = self.relaxation_stabilisation {
            non_negative("relaxation_stabilisation", c)?;
        }
        for (field, v) in [
            ("separation_penalty", Some(self.separation_penalty)),
            ("separation_penalty_end", self.separation_penalty_end),
            ("relaxation_regularisation", self.relaxation_regularisation),
        ] {
            if let Some(v) = v {
                if !(v > 0.0 && v <= 1.0) {
                    return Err(ParamError::new(
                        field,
                        format!("must be in (0, 1], got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, InitialConfiguration);

impl LoadCase for InitialConfiguration {
    fn stages(&self) -> Vec<Stage> {
        let soft = self.separation_penalty;
        let separated = self.separation_penalty_end.unwrap_or(soft);
        let with = |mut s: Stage, penalty: (f64, f64)| {
            s.penalty = penalty;
            s
        };
        let mut v = Vec::new();
        if self.twist_steps > 0 {
            v.push(with(
                Stage::fixed("twist", self.twist_steps, StageContact::Off),
                (soft, soft),
            ));
        }
        v.push(with(
            Stage::fixed(
                "separation",
                self.separation_steps,
                StageContact::AsConfigured,
            ),
            (soft, separated),
        ));
        v.push(with(
            Stage::fixed(
                "relaxation",
                self.relaxation_steps,
                if self.closing_relaxation {
                    StageContact::Closing
                } else if self.gradual_relaxation {
                    StageContact::StandardNormals
                } else {
                    StageContact::Standard
                },
            ),
            (separated, 1.0),
        ));
        if let Some(last) = v.last_mut() {
            last.stabilisation = self.relaxation_stabilisation;
            last.regularisation = (1.0, self.relaxation_regularisation.unwrap_or(1.0));
        }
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
    /// to its end value, the relaxation's from there to the law's, and the regularisation
    /// narrowed only in the relaxation, geometrically from 1.
    #[test]
    fn stages_carry_the_penalty_and_regularisation_continuations() {
        let c = case(
            "(separation_steps: 40, relaxation_steps: 30, separation_penalty: 0.0005, \
             separation_penalty_end: Some(0.005), relaxation_regularisation: Some(0.04))",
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
        let plain = case("()").stages();
        assert!(plain.iter().all(|s| s.regularisation == (1.0, 1.0)));
        for bad in [
            "(relaxation_regularisation: Some(0.0))",
            "(relaxation_regularisation: Some(2.0))",
        ] {
            let e = case(bad).validate().unwrap_err();
            assert!(e.to_string().contains("relaxation_regularisation"), "{e}");
        }
    }
}
