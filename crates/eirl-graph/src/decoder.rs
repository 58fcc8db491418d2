//! The SSGCNet decoder: load a model file, fold BatchNorm, run dense or sparse kernels.

use std::path::Path;

use rayon::prelude::*;
use rustfft::num_complex::Complex;

use crate::batchnorm::BatchNorm;
use crate::conv::Conv;
use crate::domain::{Domain, Spectrum};
use crate::error::{Error, Result};
use crate::graph_conv::graph_conv_into;
use crate::linear::Linear;
use crate::model_file::{DecoderInfo, ModelFile, Scaling};
use crate::wnfg::check_finite;

/// (in channels, out channels, kernel) of the four convolution blocks (docs/method.md §3).
pub const CONV_BLOCKS: [(usize, usize, usize); 4] = [(1, 8, 3), (8, 16, 3), (16, 32, 9), (32, 32, 9)];
/// Width of the hidden linear layer.
pub const HIDDEN: usize = 64;

/// How a model file is turned into kernels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadOptions {
    /// A linear layer whose weight density is below this runs the sparse (CSR) kernel, else the
    /// dense one. Default 0.3 (our choice: measured in `benches/graph.rs`, the dense kernel that
    /// skips zero activations wins above it). Conv layers always run nonzero tap lists.
    pub linear_sparse_below: f64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions { linear_sparse_below: 0.3 }
    }
}

/// Scratch buffers for one forward pass; reuse one per thread to avoid allocation.
#[derive(Debug, Clone)]
pub struct Workspace {
    x: Vec<f32>,
    fft: Vec<Complex<f64>>,
    /// The FFT's own scratch (so that a forward pass allocates nothing).
    fft_scratch: Vec<Complex<f64>>,
    /// Padded inputs of the four conv blocks, then the flattened 32 × N/16 features.
    bufs: Vec<Vec<f32>>,
    acc: Vec<f32>,
    hidden: Vec<f32>,
}

/// A trained SSGCNet, BatchNorm folded, ready to classify windows.
///
/// # Examples
///
/// ```no_run
/// let decoder = eirl_graph::Decoder::load("models/abcd-p0.6/decoder.safetensors")?;
/// let window = vec![0.0f32; decoder.window()];
/// let class = decoder.predict(&window)?;
/// println!("{} -> action {:?}", decoder.info().class_names[class], decoder.action(class));
/// # Ok::<(), eirl_graph::Error>(())
/// ```
pub struct Decoder {
    info: DecoderInfo,
    theta: Vec<f32>,
    convs: Vec<Conv>,
    fc1: Linear,
    fc2: Linear,
    spectrum: Option<Spectrum>,
    nonzero: (usize, usize),
}

impl std::fmt::Debug for Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoder").field("info", &self.info).field("nonzero", &self.nonzero).finish()
    }
}

fn batchnorm(file: &ModelFile<'_>, name: &str, size: usize) -> Result<BatchNorm> {
    let t = |s: &str| file.tensor(&format!("{name}.{s}"), &[size]);
    Ok(BatchNorm {
        gamma: t("weight")?,
        beta: t("bias")?,
        mean: t("running_mean")?,
        var: t("running_var")?,
        eps: file.info.bn_eps,
    })
}

fn nonzeros(w: &[f32]) -> usize {
    w.iter().filter(|v| **v != 0.0).count()
}

/// The bytes of a model file, refused above [`crate::MAX_MODEL_BYTES`] and reserved with
/// `try_reserve` (what [`Decoder::load`] reads).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::TooLarge`] when it is too large.
pub fn read_model_file(path: impl AsRef<Path>) -> Result<Vec<u8>> {
    let path = path.as_ref();
    let io = |source| Error::Io { path: path.display().to_string(), source };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    if len > crate::MAX_MODEL_BYTES as u64 {
        return Err(Error::TooLarge {
            what: "a model file",
            size: format!("{len} bytes"),
            limit: format!("{} bytes", crate::MAX_MODEL_BYTES),
        });
    }
    let mut bytes = Vec::new();
    bytes.try_reserve_exact(len as usize).map_err(|_| Error::TooLarge {
        what: "a model file",
        size: format!("{len} bytes"),
        limit: "the memory available".into(),
    })?;
    std::io::Read::read_to_end(&mut f, &mut bytes).map_err(io)?;
    Ok(bytes)
}

impl Decoder {
    /// Reads and loads a model file (see [`Decoder::from_bytes`]).
    ///
    /// # Errors
    ///
    /// [`Error::Io`] when the file cannot be read, [`Error::TooLarge`] over
    /// [`crate::MAX_MODEL_BYTES`], else those of [`Decoder::from_bytes`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::from_bytes(&read_model_file(path)?)
    }

    /// Loads a model from the bytes of a model file with the default [`LoadOptions`].
    ///
    /// # Errors
    ///
    /// [`Error::Safetensors`] for bytes that are not safetensors, [`Error::UnknownVersion`],
    /// [`Error::Metadata`], [`Error::MissingTensor`], [`Error::TensorShape`],
    /// [`Error::TensorDtype`] and [`Error::BadWeight`] for a file that is not a usable model.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        Self::from_bytes_with(bytes, LoadOptions::default())
    }

    /// Loads a model with explicit [`LoadOptions`].
    ///
    /// # Errors
    ///
    /// As [`Decoder::from_bytes`].
    pub fn from_bytes_with(bytes: &[u8], options: LoadOptions) -> Result<Self> {
        let file = ModelFile::parse(bytes)?;
        let info = file.info.clone();
        let n_win = info.window;
        let theta = file.tensor("theta", &[n_win])?;
        let (mut nz, mut total) = (0, 0);
        let mut convs = Vec::with_capacity(4);
        let mut len = n_win;
        for (i, &(cin, cout, k)) in CONV_BLOCKS.iter().enumerate() {
            let name = format!("conv{}", i + 1);
            let mut w = file.tensor(&format!("{name}.weight"), &[cout, cin, k])?;
            let mut b = file.tensor(&format!("{name}.bias"), &[cout])?;
            nz += nonzeros(&w);
            total += w.len();
            batchnorm(&file, &format!("bn{}", i + 1), cout)?.fold_into(&name, &mut w, &mut b, cin * k)?;
            convs.push(Conv::new(&w, b, cin, k, len));
            len /= 2;
        }
        let flat = CONV_BLOCKS[3].1 * len;
        let mut w1 = file.tensor("fc1.weight", &[HIDDEN, flat])?;
        let mut b1 = file.tensor("fc1.bias", &[HIDDEN])?;
        nz += nonzeros(&w1);
        total += w1.len();
        batchnorm(&file, "bn5", HIDDEN)?.fold_into("fc1", &mut w1, &mut b1, flat)?;
        let c = info.classes;
        let w2 = file.tensor("fc2.weight", &[c, HIDDEN])?;
        let b2 = file.tensor("fc2.bias", &[c])?;
        nz += nonzeros(&w2);
        total += w2.len();
        let spectrum = (info.domain == Domain::Freq).then(|| Spectrum::new(n_win));
        Ok(Decoder {
            theta,
            convs,
            fc1: Linear::new(&w1, b1, flat, options.linear_sparse_below),
            fc2: Linear::new(&w2, b2, HIDDEN, options.linear_sparse_below),
            spectrum,
            nonzero: (nz, total),
            info,
        })
    }

    /// The model's metadata.
    pub fn info(&self) -> &DecoderInfo {
        &self.info
    }

    /// The window length N the model reads.
    pub fn window(&self) -> usize {
        self.info.window
    }

    /// The number of classes C.
    pub fn classes(&self) -> usize {
        self.info.classes
    }

    /// The grid action of a class (the class → action map, always in `0..4`), `None` for a class
    /// out of range or one that moves nowhere.
    pub fn action(&self, class: usize) -> Option<usize> {
        self.info.class_to_action.get(class).copied().flatten()
    }

    /// (nonzero, total) entries of the pruned tensors (conv and linear weights) in the file.
    pub fn nonzero_weights(&self) -> (usize, usize) {
        self.nonzero
    }

    /// Weights stored per layer after loading (conv taps, then fc1, fc2), and whether fc1 and fc2
    /// run the sparse kernel.
    pub fn kernel_summary(&self) -> (Vec<usize>, [bool; 2]) {
        let mut stored: Vec<usize> = self.convs.iter().map(Conv::nnz).collect();
        stored.push(self.fc1.stored());
        stored.push(self.fc2.stored());
        (stored, [self.fc1.is_sparse(), self.fc2.is_sparse()])
    }

    /// Fresh scratch buffers for [`Decoder::logits_with`].
    pub fn workspace(&self) -> Workspace {
        let mut bufs: Vec<Vec<f32>> = CONV_BLOCKS
            .iter()
            .zip(&self.convs)
            .map(|(&(cin, _, _), conv)| vec![0.0; conv.input_size(cin)])
            .collect();
        bufs.push(vec![0.0; CONV_BLOCKS[3].1 * self.info.window / 16]);
        Workspace {
            x: vec![0.0; self.info.window],
            fft: Vec::with_capacity(self.info.window),
            fft_scratch: self.spectrum.as_ref().map_or_else(Vec::new, Spectrum::scratch),
            bufs,
            acc: vec![0.0; self.info.window],
            hidden: vec![0.0; HIDDEN],
        }
    }

    fn check(&self, window: &[f32], index: usize) -> Result<()> {
        if window.len() != self.info.window {
            return Err(Error::WindowLength { got: window.len(), expected: self.info.window });
        }
        check_finite(window, index)
    }

    /// The forward pass on a window whose length and finiteness the caller checked (for
    /// [`crate::OnlineDecoder`], which checks samples as they arrive).
    pub(crate) fn forward_checked(&self, window: &[f32], ws: &mut Workspace, logits: &mut [f32]) {
        debug_assert!(window.len() == self.info.window && logits.len() == self.info.classes);
        self.forward(window, ws, logits);
    }

    /// The forward pass on a checked window (the kernels compiled for the best instruction set the
    /// CPU has, chosen at run time; see [`forward`]).
    fn forward(&self, window: &[f32], ws: &mut Workspace, logits: &mut [f32]) {
        forward(self, window, ws, logits);
    }

    /// The logits of one window into `logits` (length C), with caller-owned scratch.
    ///
    /// # Errors
    ///
    /// [`Error::WindowLength`] for a window not of length N, [`Error::NonFinite`] for a NaN or
    /// infinite sample; a `logits` slice of the wrong length is a [`Error::WindowLength`] on C.
    pub fn logits_with(&self, window: &[f32], ws: &mut Workspace, logits: &mut [f32]) -> Result<()> {
        self.check(window, 0)?;
        if logits.len() != self.info.classes {
            return Err(Error::WindowLength { got: logits.len(), expected: self.info.classes });
        }
        self.forward(window, ws, logits);
        Ok(())
    }

    /// The logits (length C) of one window.
    ///
    /// # Errors
    ///
    /// As [`Decoder::logits_with`].
    pub fn logits(&self, window: &[f32]) -> Result<Vec<f32>> {
        let mut out = vec![0.0; self.info.classes];
        self.logits_with(window, &mut self.workspace(), &mut out)?;
        Ok(out)
    }

    /// The class of one window (the first largest logit).
    ///
    /// # Errors
    ///
    /// As [`Decoder::logits_with`].
    pub fn predict(&self, window: &[f32]) -> Result<usize> {
        self.logits(window).map(|l| argmax(&l))
    }

    /// The class of one window, with caller-owned scratch (no allocation).
    ///
    /// # Errors
    ///
    /// As [`Decoder::logits_with`].
    pub fn predict_with(&self, window: &[f32], ws: &mut Workspace) -> Result<usize> {
        let mut out = [0.0f32; 16];
        let c = self.info.classes;
        if c <= out.len() {
            self.logits_with(window, ws, &mut out[..c])?;
            Ok(argmax(&out[..c]))
        } else {
            let mut v = vec![0.0; c];
            self.logits_with(window, ws, &mut v)?;
            Ok(argmax(&v))
        }
    }

    fn check_batch(&self, windows: &[f32]) -> Result<()> {
        let n = self.info.window;
        if !windows.len().is_multiple_of(n) {
            return Err(Error::BatchLength { got: windows.len(), window: n });
        }
        windows.chunks_exact(n).enumerate().try_for_each(|(i, w)| check_finite(w, i))
    }

    /// The logits of a batch of windows given row-major (B × N), as B × C row-major, in parallel
    /// (rayon; one workspace per worker). The result does not depend on the thread count.
    ///
    /// # Errors
    ///
    /// [`Error::BatchLength`] when the length is not a multiple of N, [`Error::NonFinite`]
    /// (naming the window) for a NaN or infinite sample.
    pub fn logits_batch(&self, windows: &[f32]) -> Result<Vec<f32>> {
        self.check_batch(windows)?;
        let c = self.info.classes;
        let mut out = vec![0.0f32; windows.len() / self.info.window * c];
        out.par_chunks_mut(c)
            .zip(windows.par_chunks(self.info.window))
            .for_each_init(|| self.workspace(), |ws, (o, w)| self.forward(w, ws, o));
        Ok(out)
    }

    /// The classes of a batch of windows (B × N row-major), in parallel.
    ///
    /// # Errors
    ///
    /// As [`Decoder::logits_batch`].
    pub fn predict_batch(&self, windows: &[f32]) -> Result<Vec<usize>> {
        let c = self.info.classes;
        Ok(self.logits_batch(windows)?.chunks_exact(c).map(argmax).collect())
    }
}

/// The forward pass of `dec` on a checked window.
///
/// Compiled once per instruction set (AVX-512, AVX2, AVX, NEON and the baseline) and dispatched at
/// run time by `multiversion`: the kernels it inlines vectorise wider where the CPU allows. No
/// floating-point contraction is enabled, so every version computes the same sums in the same
/// order and returns bit-identical logits.
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
fn forward(dec: &Decoder, window: &[f32], ws: &mut Workspace, logits: &mut [f32]) {
    let Workspace { x, fft, fft_scratch, bufs, acc, hidden } = ws;
    match dec.info.scaling {
        Scaling::Raw => x.copy_from_slice(window),
        Scaling::Standardize => {
            let len = window.len() as f64;
            let mean = window.iter().map(|&v| f64::from(v)).sum::<f64>() / len;
            let var = window.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / len;
            let sd = var.sqrt().max(1e-12);
            for (o, &v) in x.iter_mut().zip(window) {
                *o = ((f64::from(v) - mean) / sd) as f32;
            }
        }
    }
    if let Some(spec) = &dec.spectrum {
        acc.copy_from_slice(x);
        spec.magnitudes(acc, fft, fft_scratch, x);
    }
    let pad0 = dec.convs[0].pad;
    graph_conv_into(x, &dec.theta, dec.info.n, &mut acc[..]);
    bufs[0][pad0..pad0 + x.len()].copy_from_slice(acc);
    for (l, conv) in dec.convs.iter().enumerate() {
        let (head, tail) = bufs.split_at_mut(l + 1);
        let (stride, pad) = match dec.convs.get(l + 1) {
            Some(next) => (next.len + 2 * next.pad, next.pad),
            None => (conv.len / 2, 0),
        };
        conv.forward(&head[l], acc, &mut tail[0], stride, pad);
    }
    dec.fc1.forward(&bufs[4], hidden);
    for h in hidden.iter_mut() {
        *h = h.max(0.0);
    }
    dec.fc2.forward(hidden, logits);
}

/// The index of the first largest value.
pub(crate) fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}
