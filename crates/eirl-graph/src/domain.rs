//! The domain of the graph: the raw window or its magnitude spectrum.

use std::str::FromStr;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::error::Error;

/// Where the WNFG is built: on the samples (`Time`) or on |FFT(x)|, N bins (`Freq`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Domain {
    /// The window's samples.
    Time,
    /// The magnitudes of the window's discrete Fourier transform (all N bins).
    Freq,
}

impl Domain {
    /// The name used in model files and the Python API (`"time"`, `"freq"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Domain::Time => "time",
            Domain::Freq => "freq",
        }
    }
}

impl FromStr for Domain {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "time" => Ok(Domain::Time),
            "freq" => Ok(Domain::Freq),
            other => Err(Error::Domain(other.to_string())),
        }
    }
}

/// A planned forward FFT of one length, computing |FFT(x)| in f64 (as the torch side does).
#[derive(Clone)]
pub struct Spectrum {
    fft: Arc<dyn Fft<f64>>,
    len: usize,
}

impl std::fmt::Debug for Spectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spectrum").field("len", &self.len).finish()
    }
}

impl Spectrum {
    /// Plans the transform of windows of `len` samples.
    pub fn new(len: usize) -> Self {
        Spectrum { fft: FftPlanner::new().plan_fft_forward(len), len }
    }

    /// A scratch buffer of the length the planned transform needs.
    pub(crate) fn scratch(&self) -> Vec<Complex<f64>> {
        vec![Complex::new(0.0, 0.0); self.fft.get_inplace_scratch_len()]
    }

    /// Writes |FFT(x)| into `out` (both of the planned length), using `buf` and `scratch` (of
    /// [`Spectrum::scratch`]'s length; resized if not) as scratch.
    pub(crate) fn magnitudes(
        &self,
        x: &[f32],
        buf: &mut Vec<Complex<f64>>,
        scratch: &mut Vec<Complex<f64>>,
        out: &mut [f32],
    ) {
        buf.clear();
        buf.extend(x.iter().map(|&v| Complex::new(f64::from(v), 0.0)));
        scratch.resize(self.fft.get_inplace_scratch_len(), Complex::new(0.0, 0.0));
        self.fft.process_with_scratch(buf, scratch);
        for (o, c) in out.iter_mut().zip(buf.iter()) {
            *o = c.norm() as f32;
        }
    }

    /// |FFT(x)| of a window of the planned length.
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; self.len.min(x.len())];
        let mut buf = Vec::with_capacity(self.len);
        let mut scratch = self.scratch();
        if x.len() == self.len {
            self.magnitudes(x, &mut buf, &mut scratch, &mut out);
        }
        out
    }
}

/// |FFT(x)| of `x` (N bins).
///
/// # Examples
///
/// ```
/// let s = eirl_graph::spectrum(&[1.0, 0.0, 0.0, 0.0]);
/// assert_eq!(s, vec![1.0; 4]);
/// ```
pub fn spectrum(x: &[f32]) -> Vec<f32> {
    Spectrum::new(x.len()).apply(x)
}
