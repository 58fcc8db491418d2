//! Reading the model file exported from torch (`python/eirl/train/export.py`).
//!
//! A safetensors file with float32 tensors under torch's `state_dict` names; a pruned tensor `X`
//! is stored as `X.mask` (uint8, nonzero flags packed little-endian: bit b of byte i is entry
//! 8i + b) and `X.values` (float32, its nonzero entries in row-major order), its shape listed in
//! the config's `masked_shapes`. Metadata: `format` = `eirl-ssgcnet`, `format_version` = `1`,
//! `config` (JSON) and `metrics` (JSON).

use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors};
use serde_json::Value;

use crate::domain::Domain;
use crate::error::{Error, Result};

/// The `format` metadata value of a decoder file.
pub const FORMAT: &str = "eirl-ssgcnet";
/// The `format_version` this build reads.
pub const FORMAT_VERSION: &str = "1";

/// Input scaling applied to a window before the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scaling {
    /// Raw integer samples (the authors' choice).
    Raw,
    /// Per window: zero mean, unit (population) standard deviation.
    Standardize,
}

impl Scaling {
    /// The name used in model files (`"raw"`, `"standardize"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Scaling::Raw => "raw",
            Scaling::Standardize => "standardize",
        }
    }
}

/// Everything the model file says about the decoder besides its weights.
#[derive(Debug, Clone, PartialEq)]
pub struct DecoderInfo {
    /// The task it was trained on (`ABCD`, `A-E`, ...).
    pub task: String,
    /// Number of classes C.
    pub classes: usize,
    /// One name per class.
    pub class_names: Vec<String>,
    /// Window length N.
    pub window: usize,
    /// Neighbourhood field n of the WNFG.
    pub n: usize,
    /// Domain of the graph.
    pub domain: Domain,
    /// Input scaling.
    pub scaling: Scaling,
    /// Class i → grid action `class_to_action[i]` (0 LEFT, 1 DOWN, 2 RIGHT, 3 UP), `None` for a
    /// class that moves nowhere (`null` in the file: the fifth class of a five-class task).
    pub class_to_action: Vec<Option<usize>>,
    /// ADMM pruning rate p (0 for a dense model).
    pub pruning_rate: f64,
    /// BatchNorm ε.
    pub bn_eps: f64,
    /// Confusion matrix of the cross-validation (rows true class, columns predicted), if stored.
    pub confusion: Option<Vec<Vec<u64>>>,
    /// The `metrics` JSON as stored (cross-validation table, settings).
    pub metrics: Value,
}

fn meta_err(msg: impl Into<String>) -> Error {
    Error::Metadata(msg.into())
}

fn get_usize(cfg: &Value, key: &str) -> Result<usize> {
    cfg.get(key)
        .and_then(Value::as_u64)
        .map(|v| v as usize)
        .ok_or_else(|| meta_err(format!("config field {key:?} is missing or not a non-negative integer")))
}

fn get_f64(cfg: &Value, key: &str) -> Result<f64> {
    cfg.get(key)
        .and_then(Value::as_f64)
        .ok_or_else(|| meta_err(format!("config field {key:?} is missing or not a number")))
}

fn get_str<'a>(cfg: &'a Value, key: &str) -> Result<&'a str> {
    cfg.get(key)
        .and_then(Value::as_str)
        .ok_or_else(|| meta_err(format!("config field {key:?} is missing or not a string")))
}

/// A parsed model file: its info, and the tensors decoded to dense f32.
pub(crate) struct ModelFile<'a> {
    pub info: DecoderInfo,
    st: SafeTensors<'a>,
    masked: HashMap<String, Vec<usize>>,
}

impl<'a> ModelFile<'a> {
    /// Parses the metadata and checks the format version.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| Error::Safetensors(e.to_string()))?;
        let empty = HashMap::new();
        let meta = header.metadata().as_ref().unwrap_or(&empty);
        match meta.get("format") {
            Some(f) if f == FORMAT => {}
            Some(f) => return Err(meta_err(format!("format is {f:?}, expected {FORMAT:?}"))),
            None => return Err(meta_err("the \"format\" entry is missing")),
        }
        match meta.get("format_version") {
            Some(v) if v == FORMAT_VERSION => {}
            Some(v) => return Err(Error::UnknownVersion(v.clone())),
            None => return Err(meta_err("the \"format_version\" entry is missing")),
        }
        let cfg: Value =
            meta.get("config").ok_or_else(|| meta_err("the \"config\" entry is missing")).and_then(|c| {
                serde_json::from_str(c).map_err(|e| meta_err(format!("config is not JSON: {e}")))
            })?;
        let metrics: Value = match meta.get("metrics") {
            Some(m) => serde_json::from_str(m).map_err(|e| meta_err(format!("metrics is not JSON: {e}")))?,
            None => Value::Null,
        };
        let info = parse_info(&cfg, metrics)?;
        let mut masked = HashMap::new();
        if let Some(shapes) = cfg.get("masked_shapes").and_then(Value::as_object) {
            for (name, shape) in shapes {
                let dims = shape
                    .as_array()
                    .and_then(|a| {
                        a.iter().map(|d| d.as_u64().map(|d| d as usize)).collect::<Option<Vec<_>>>()
                    })
                    .ok_or_else(|| meta_err(format!("masked shape of {name:?} is not a list of sizes")))?;
                masked.insert(name.clone(), dims);
            }
        }
        let st = SafeTensors::deserialize(bytes).map_err(|e| Error::Safetensors(e.to_string()))?;
        Ok(ModelFile { info, st, masked })
    }

    fn raw(&self, name: &str, dtype: Dtype, expected: &'static str) -> Result<(Vec<usize>, &'a [u8])> {
        let view = self.st.tensor(name).map_err(|_| Error::MissingTensor(name.to_string()))?;
        if view.dtype() != dtype {
            return Err(Error::TensorDtype {
                name: name.to_string(),
                got: format!("{:?}", view.dtype()),
                expected,
            });
        }
        Ok((view.shape().to_vec(), view.data()))
    }

    /// The tensor `name` of shape `shape` as dense row-major f32 (decoding a masked tensor).
    pub fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let numel = shape
            .iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .ok_or_else(|| shape_err(name, Vec::new(), shape))?;
        let values = if let Some(stored) = self.masked.get(name) {
            if stored != shape {
                return Err(shape_err(name, stored.clone(), shape));
            }
            let mask_name = format!("{name}.mask");
            let (mshape, mask) = self.raw(&mask_name, Dtype::U8, "U8")?;
            if mshape != [numel.div_ceil(8)] {
                return Err(shape_err(&mask_name, mshape, &[numel.div_ceil(8)]));
            }
            let kept: usize = mask.iter().map(|b| b.count_ones() as usize).sum();
            let values_name = format!("{name}.values");
            let (vshape, vbytes) = self.raw(&values_name, Dtype::F32, "F32")?;
            if vshape != [kept] || (!numel.is_multiple_of(8) && mask[numel / 8] >> (numel % 8) != 0) {
                return Err(shape_err(&values_name, vshape, &[kept]));
            }
            let mut vals = floats(vbytes).into_iter();
            let mut dense = vec![0.0f32; numel];
            for (i, d) in dense.iter_mut().enumerate() {
                if mask[i / 8] >> (i % 8) & 1 == 1 {
                    *d = vals.next().unwrap_or(0.0);
                }
            }
            dense
        } else {
            let (got, bytes) = self.raw(name, Dtype::F32, "F32")?;
            if got != shape {
                return Err(shape_err(name, got, shape));
            }
            floats(bytes)
        };
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::BadWeight { name: name.to_string(), index, value: values[index] });
        }
        Ok(values)
    }
}

fn shape_err(name: &str, got: Vec<usize>, expected: &[usize]) -> Error {
    Error::TensorShape { name: name.to_string(), got, expected: expected.to_vec() }
}

fn floats(bytes: &[u8]) -> Vec<f32> {
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

fn parse_info(cfg: &Value, metrics: Value) -> Result<DecoderInfo> {
    let classes = get_usize(cfg, "classes")?;
    if classes < 2 {
        return Err(meta_err(format!("classes is {classes}, expected at least 2")));
    }
    let class_names: Vec<String> = cfg
        .get("class_names")
        .and_then(Value::as_array)
        .and_then(|a| a.iter().map(|s| s.as_str().map(str::to_string)).collect())
        .ok_or_else(|| meta_err("config field \"class_names\" is missing or not a list of strings"))?;
    if class_names.len() != classes {
        return Err(meta_err(format!("{} class names for {classes} classes", class_names.len())));
    }
    let window = get_usize(cfg, "window")?;
    if window < 16 || window % 16 != 0 {
        return Err(meta_err(format!("window {window} is not a positive multiple of 16")));
    }
    let n = get_usize(cfg, "n")?;
    if n == 0 || n >= window {
        return Err(meta_err(format!("neighbourhood field {n} is outside 1..{}", window - 1)));
    }
    let domain = get_str(cfg, "domain")?.parse::<Domain>().map_err(|e| meta_err(e.to_string()))?;
    let scaling = match get_str(cfg, "scaling")? {
        "raw" => Scaling::Raw,
        "standardize" => Scaling::Standardize,
        other => return Err(meta_err(format!("unknown scaling {other:?}"))),
    };
    let class_to_action: Vec<Option<usize>> = cfg
        .get("class_to_action")
        .and_then(Value::as_array)
        .and_then(|a| {
            a.iter()
                .map(|v| if v.is_null() { Some(None) } else { v.as_u64().map(|v| Some(v as usize)) })
                .collect()
        })
        .ok_or_else(|| {
            meta_err("config field \"class_to_action\" is missing or not a list of integers (or null)")
        })?;
    if class_to_action.len() != classes {
        return Err(meta_err(format!(
            "class_to_action has {} entries for {classes} classes",
            class_to_action.len()
        )));
    }
    if let Some((class, action)) =
        class_to_action.iter().enumerate().find_map(|(c, a)| a.filter(|&a| a >= 4).map(|a| (c, a)))
    {
        return Err(meta_err(format!(
            "class_to_action maps class {class} to action {action}: actions are 0 LEFT, 1 DOWN, 2 RIGHT, 3 UP (null: no move)"
        )));
    }
    let pruning_rate = get_f64(cfg, "pruning_rate")?;
    if !(0.0..1.0).contains(&pruning_rate) {
        return Err(meta_err(format!("pruning rate {pruning_rate} is outside [0, 1)")));
    }
    let bn_eps = get_f64(cfg, "bn_eps")?;
    if bn_eps.is_nan() || bn_eps <= 0.0 {
        return Err(meta_err(format!("bn_eps {bn_eps} is not positive")));
    }
    let confusion = metrics.get("confusion").and_then(Value::as_array).and_then(|rows| {
        rows.iter().map(|r| r.as_array().and_then(|r| r.iter().map(Value::as_u64).collect())).collect()
    });
    let task = cfg.get("task").and_then(Value::as_str).unwrap_or("").to_string();
    Ok(DecoderInfo {
        task,
        classes,
        class_names,
        window,
        n,
        domain,
        scaling,
        class_to_action,
        pruning_rate,
        bn_eps,
        confusion,
        metrics,
    })
}
