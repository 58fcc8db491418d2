//! Folding an eval-mode BatchNorm into the conv or linear layer before it.
//!
//! BN(y) = γ (y − μ) / √(σ² + ε) + β is affine per output channel o, so with
//! s_o = γ_o / √(σ²_o + ε) the pair (W, b) becomes (s_o W_o, s_o (b_o − μ_o) + β_o).
//! Pruned (zero) weights stay exactly zero.

use crate::error::{Error, Result};

/// The eval-mode statistics and affine parameters of one BatchNorm layer.
pub(crate) struct BatchNorm {
    pub gamma: Vec<f32>,
    pub beta: Vec<f32>,
    pub mean: Vec<f32>,
    pub var: Vec<f32>,
    pub eps: f64,
}

impl BatchNorm {
    /// Scales `weight` (`out` rows of `row` entries) and `bias` in place.
    pub fn fold_into(&self, name: &str, weight: &mut [f32], bias: &mut [f32], row: usize) -> Result<()> {
        for (o, b) in bias.iter_mut().enumerate() {
            let var = f64::from(self.var[o]);
            if var.is_nan() || var < 0.0 {
                return Err(Error::BadWeight {
                    name: format!("{name}.running_var"),
                    index: o,
                    value: self.var[o],
                });
            }
            let s = f64::from(self.gamma[o]) / (var + self.eps).sqrt();
            for w in &mut weight[o * row..(o + 1) * row] {
                *w = (f64::from(*w) * s) as f32;
            }
            *b = ((f64::from(*b) - f64::from(self.mean[o])) * s + f64::from(self.beta[o])) as f32;
        }
        Ok(())
    }
}
