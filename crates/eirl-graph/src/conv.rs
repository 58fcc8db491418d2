//! A Conv1d (stride 1, "same" padding) with BatchNorm folded in, followed by ReLU and MaxPool(2),
//! run as per-output lists of nonzero taps.
//!
//! Each nonzero weight w_{o,c,k} is one AXPY over the output length: `out_o[t] += w · in_c[t + k]`
//! on the zero-padded input, a contiguous loop the compiler vectorises. Pruned taps are simply
//! absent, so the work is proportional to the nonzero count; a dense layer holds all its taps.

/// One convolution block.
pub(crate) struct Conv {
    /// Output channels.
    pub cout: usize,
    /// Input length (before pooling; the output length is `len / 2`).
    pub len: usize,
    /// Padding on each side of the input rows (`k / 2`).
    pub pad: usize,
    bias: Vec<f32>,
    /// Taps of output o are `ptr[o]..ptr[o + 1]`.
    ptr: Vec<usize>,
    /// Offset of a tap into the padded input: `c · (len + 2 pad) + k`.
    off: Vec<usize>,
    w: Vec<f32>,
}

impl Conv {
    /// A block from folded weights (cout, cin, k) and bias; zero weights are dropped.
    pub fn new(weight: &[f32], bias: Vec<f32>, cin: usize, k: usize, len: usize) -> Self {
        let cout = bias.len();
        let pad = k / 2;
        let stride = len + 2 * pad;
        let (mut ptr, mut off, mut w) = (vec![0], Vec::new(), Vec::new());
        for o in 0..cout {
            for c in 0..cin {
                for t in 0..k {
                    let v = weight[(o * cin + c) * k + t];
                    if v != 0.0 {
                        off.push(c * stride + t);
                        w.push(v);
                    }
                }
            }
            ptr.push(w.len());
        }
        Conv { cout, len, pad, bias, ptr, off, w }
    }

    /// Stored (nonzero) taps.
    pub fn nnz(&self) -> usize {
        self.w.len()
    }

    /// Size of this block's padded input buffer for `cin` channels.
    pub fn input_size(&self, cin: usize) -> usize {
        cin * (self.len + 2 * self.pad)
    }

    /// conv → ReLU → MaxPool(2) from the padded `input` into the rows of `next`
    /// (row o at `o · next_stride + next_pad`), using `acc` (≥ len) as scratch.
    ///
    /// Outputs are computed in register blocks of [`BLOCK`] samples (every tap of the output
    /// accumulated into the block before it is stored); a tail shorter than a block runs AXPYs.
    pub fn forward(
        &self,
        input: &[f32],
        acc: &mut [f32],
        next: &mut [f32],
        next_stride: usize,
        next_pad: usize,
    ) {
        let len = self.len;
        let acc = &mut acc[..len];
        let blocked = len - len % BLOCK;
        for o in 0..self.cout {
            let taps = self.ptr[o]..self.ptr[o + 1];
            let (offs, ws) = (&self.off[taps.clone()], &self.w[taps]);
            for t0 in (0..blocked).step_by(BLOCK) {
                let mut a = [self.bias[o]; BLOCK];
                for (&off, &w) in offs.iter().zip(ws) {
                    let src = &input[off + t0..off + t0 + BLOCK];
                    for (ai, xi) in a.iter_mut().zip(src) {
                        *ai += w * xi;
                    }
                }
                acc[t0..t0 + BLOCK].copy_from_slice(&a);
            }
            if blocked < len {
                let tail = &mut acc[blocked..];
                tail.fill(self.bias[o]);
                for (&off, &w) in offs.iter().zip(ws) {
                    for (a, x) in tail.iter_mut().zip(&input[off + blocked..off + len]) {
                        *a += w * x;
                    }
                }
            }
            let start = o * next_stride + next_pad;
            for (d, pair) in next[start..start + len / 2].iter_mut().zip(acc.chunks_exact(2)) {
                *d = pair[0].max(pair[1]).max(0.0);
            }
        }
    }
}

/// Output samples accumulated in registers at once.
const BLOCK: usize = 32;
