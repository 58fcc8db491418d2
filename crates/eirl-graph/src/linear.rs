//! A linear layer (BatchNorm folded in where one follows), dense or sparse by its density.
//!
//! Dense: the weight is stored transposed (input-major) and the output accumulates
//! `y += x_i · W[:, i]` over the nonzero inputs only (after a ReLU about half of them are zero).
//! Sparse (CSR rows): `y_o = b_o + Σ_nz w · x_idx`, for layers pruned below the density threshold.

/// One linear layer y = W x + b.
pub(crate) enum Linear {
    /// Transposed dense weight (inputs × outputs).
    Dense { wt: Vec<f32>, bias: Vec<f32> },
    /// CSR rows.
    Sparse { ptr: Vec<usize>, idx: Vec<u32>, w: Vec<f32>, bias: Vec<f32> },
}

impl Linear {
    /// From a row-major weight (outputs × inputs); sparse when its density is below `sparse_below`.
    pub fn new(weight: &[f32], bias: Vec<f32>, inputs: usize, sparse_below: f64) -> Self {
        let outputs = bias.len();
        let nnz = weight.iter().filter(|w| **w != 0.0).count();
        if (nnz as f64) < sparse_below * weight.len() as f64 {
            let (mut ptr, mut idx, mut w) = (vec![0], Vec::with_capacity(nnz), Vec::with_capacity(nnz));
            for o in 0..outputs {
                for (i, &v) in weight[o * inputs..(o + 1) * inputs].iter().enumerate() {
                    if v != 0.0 {
                        idx.push(i as u32);
                        w.push(v);
                    }
                }
                ptr.push(w.len());
            }
            Linear::Sparse { ptr, idx, w, bias }
        } else {
            let mut wt = vec![0.0f32; weight.len()];
            for o in 0..outputs {
                for i in 0..inputs {
                    wt[i * outputs + o] = weight[o * inputs + i];
                }
            }
            Linear::Dense { wt, bias }
        }
    }

    /// Stored weights (all of them for a dense layer).
    pub fn stored(&self) -> usize {
        match self {
            Linear::Dense { wt, .. } => wt.len(),
            Linear::Sparse { w, .. } => w.len(),
        }
    }

    /// Whether the layer runs the sparse kernel.
    pub fn is_sparse(&self) -> bool {
        matches!(self, Linear::Sparse { .. })
    }

    /// y = W x + b.
    #[inline(always)]
    pub fn forward(&self, x: &[f32], y: &mut [f32]) {
        match self {
            Linear::Dense { wt, bias } => {
                let outputs = bias.len();
                y.copy_from_slice(bias);
                for (i, &v) in x.iter().enumerate() {
                    if v != 0.0 {
                        for (a, w) in y.iter_mut().zip(&wt[i * outputs..(i + 1) * outputs]) {
                            *a += v * w;
                        }
                    }
                }
            }
            Linear::Sparse { ptr, idx, w, bias } => {
                for (o, out) in y.iter_mut().enumerate() {
                    let mut s = bias[o];
                    for t in ptr[o]..ptr[o + 1] {
                        s += w[t] * x[idx[t] as usize];
                    }
                    *out = s;
                }
            }
        }
    }
}
