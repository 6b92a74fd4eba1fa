//! Total strain energy.

use tela_core::prelude::*;

/// Total strain energy of the filaments: column `strain_energy`.
#[derive(Debug, Clone, Default, Serialize, Deserialize, Params)]
pub struct Energy;
impl Validate for Energy {}
register_plugin!(tela_core::probe::Probe, Energy, unit);

impl Probe for Energy {
    fn columns(&self, _: &Model, _: &tela_core::probe::Names) -> Result<Vec<String>> {
        Ok(vec!["strain_energy".into()])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        out.push(cx.energy);
    }
}
