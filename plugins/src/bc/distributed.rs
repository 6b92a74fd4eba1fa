//! A dead load distributed uniformly along a filament [force/length], lumped consistently on
//! its nodes (each element's share ½ q L_e on each of its two nodes).

use super::resolve_filament;
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// A uniform dead line load on a whole filament: q [force per reference length], ramped.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct DistributedLoad {
    /// The loaded filament.
    pub filament: String,
    /// Load per unit reference length [force/length], global frame.
    pub load: [f64; 3],
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for DistributedLoad {
    fn validate(&self) -> Result<(), ParamError> {
        if self.load.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new("load", "must be finite"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, DistributedLoad);

impl BoundaryCondition for DistributedLoad {
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve_filament(cx, &self.filament, &self.stage).map(|_| ())
    }
    fn loads(
        &self,
        cx: &BcContext,
        ls: &LoadState,
        _q: &[f64],
        f: &mut [f64],
        _t: Option<&mut dyn TangentSink>,
    ) {
        let m = cx.model;
        let (fi, fil) = m.filament(&self.filament).expect("checked");
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        let q = Vector3::from(self.load) * a;
        let set = &m.elements[fi];
        for e in 0..set.len() {
            let nodes = set.nodes(e);
            let (na, nb) = (
                fil.first_node + nodes[0],
                fil.first_node + nodes[nodes.len() - 1],
            );
            let le = (m.position(&m.reference, nb) - m.position(&m.reference, na)).norm();
            for n in [na, nb] {
                for c in 0..3 {
                    f[m.dof(n, m.layout.position + c)] += 0.5 * le * q[c];
                }
            }
        }
    }
}
