//! How a hyperparameter changes over a run (ML-Agents' `*_schedule` keys).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    Linear,
    Constant,
}

impl Schedule {
    /// The value at `progress` ∈ [0, 1] of training, decaying linearly to `floor`.
    pub fn at(self, initial: f64, floor: f64, progress: f64) -> f64 {
        match self {
            Schedule::Constant => initial,
            Schedule::Linear => (initial - (initial - floor) * progress.clamp(0.0, 1.0)).max(floor),
        }
    }
}
