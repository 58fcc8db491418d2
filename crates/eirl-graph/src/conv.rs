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
    /// Outputs are computed in register blocks of [`BLOCK`] samples: every tap of the output is
    /// accumulated into the block before it is stored, the even taps into one partial sum and the
    /// odd ones into another, so consecutive taps do not wait on each other's additions (with one
    /// sum the loop was bound by the latency of the vector add). A tail shorter than a block runs
    /// AXPYs. Inlined into the decoder's forward pass, which is compiled per instruction set.
    #[inline(always)]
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
            let bias = self.bias[o];
            for t0 in (0..blocked).step_by(BLOCK) {
                // even taps into `a`, odd taps into `b`: two independent chains of additions
                let (mut a, mut b) = ([bias; BLOCK], [0.0f32; BLOCK]);
                let (pairs_o, pairs_w) = (offs.chunks_exact(2), ws.chunks_exact(2));
                let (last_o, last_w) = (pairs_o.remainder(), pairs_w.remainder());
                for (o2, w2) in pairs_o.zip(pairs_w) {
                    let (x0, x1) =
                        (&input[o2[0] + t0..o2[0] + t0 + BLOCK], &input[o2[1] + t0..o2[1] + t0 + BLOCK]);
                    for (ai, xi) in a.iter_mut().zip(x0) {
                        *ai += w2[0] * xi;
                    }
                    for (bi, xi) in b.iter_mut().zip(x1) {
                        *bi += w2[1] * xi;
                    }
                }
                for (&off, &w) in last_o.iter().zip(last_w) {
                    for (ai, xi) in a.iter_mut().zip(&input[off + t0..off + t0 + BLOCK]) {
                        *ai += w * xi;
                    }
                }
                for ((d, ai), bi) in acc[t0..t0 + BLOCK].iter_mut().zip(&a).zip(&b) {
                    *d = ai + bi;
                }
            }
            let t0 = blocked;
            if t0 < len {
                let tail = &mut acc[t0..];
                tail.fill(bias);
                for (&off, &w) in offs.iter().zip(ws) {
                    for (a, x) in tail.iter_mut().zip(&input[off + t0..off + len]) {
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

/// Output samples accumulated in registers at once (two partial sums of this many samples).
const BLOCK: usize = 32;

#[cfg(test)]
mod tests {
    use super::Conv;

    /// conv → ReLU → MaxPool(2) computed the plain way, in f64.
    fn reference(weight: &[f32], bias: &[f32], x: &[f32], cin: usize, k: usize, len: usize) -> Vec<f64> {
        let pad = k / 2;
        let mut out = Vec::new();
        for (o, &b) in bias.iter().enumerate() {
            let conv: Vec<f64> = (0..len)
                .map(|t| {
                    let mut s = f64::from(b);
                    for c in 0..cin {
                        for j in 0..k {
                            let i = t + j;
                            if i >= pad && i - pad < len {
                                s += f64::from(weight[(o * cin + c) * k + j])
                                    * f64::from(x[c * len + i - pad]);
                            }
                        }
                    }
                    s
                })
                .collect();
            out.extend(conv.chunks_exact(2).map(|p| p[0].max(p[1]).max(0.0)));
        }
        out
    }

    #[test]
    fn blocked_kernel_equals_the_plain_convolution_for_every_length_and_tap_count() {
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        };
        for &(cin, cout, k) in &[(1, 3, 3), (3, 4, 9), (2, 5, 1)] {
            for len in [2, 16, 30, 32, 34, 48, 64, 96, 128] {
                for keep in [0.0f32, 0.3, 1.0] {
                    // pruned weights: a share `keep` survive, so taps counts are even and odd
                    let weight: Vec<f32> =
                        (0..cout * cin * k).map(|_| if next().abs() < keep { next() } else { 0.0 }).collect();
                    let bias: Vec<f32> = (0..cout).map(|_| next()).collect();
                    let x: Vec<f32> = (0..cin * len).map(|_| next() * 50.0).collect();
                    let conv = Conv::new(&weight, bias.clone(), cin, k, len);
                    let stride = len + 2 * conv.pad;
                    let mut input = vec![0.0; conv.input_size(cin)];
                    for c in 0..cin {
                        input[c * stride + conv.pad..c * stride + conv.pad + len]
                            .copy_from_slice(&x[c * len..(c + 1) * len]);
                    }
                    let (mut acc, mut out) = (vec![0.0; len], vec![0.0; cout * (len / 2)]);
                    conv.forward(&input, &mut acc, &mut out, len / 2, 0);
                    let want = reference(&weight, &bias, &x, cin, k, len);
                    for (i, (&g, &w)) in out.iter().zip(&want).enumerate() {
                        assert!(
                            (f64::from(g) - w).abs() <= 1e-4 * w.abs().max(1.0),
                            "{cin} {k} {len} {i}: {g} vs {w}"
                        );
                    }
                }
            }
        }
    }
}
