//! plots
use super::FidelityReport;
pub struct Case<'a> { pub label: String, pub report: &'a FidelityReport }
pub fn plot_sinacori() {}
pub fn plot_criteria_3d() {}
pub fn plot_fidelity() {}
