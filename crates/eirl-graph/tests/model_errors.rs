//! Every bad input of the decoder is a typed error: windows, batches and model files.
#![expect(clippy::unwrap_used, reason = "test helpers fail loudly on a broken fixture")]

use std::collections::HashMap;
use std::path::PathBuf;

use eirl_graph::{Decoder, Error};
use safetensors::SafeTensors;
use safetensors::tensor::{Dtype, TensorView};

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder").join(name))
        .unwrap()
}

/// The fixture's pruned model with tensors edited by `edit` and metadata by `meta`.
fn rewrite(
    edit: impl FnOnce(&mut Vec<(String, Dtype, Vec<usize>, Vec<u8>)>),
    meta: impl FnOnce(&mut HashMap<String, String>),
) -> Vec<u8> {
    let bytes = fixture("pruned.safetensors");
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let mut m = header.metadata().clone().unwrap();
    let mut tensors: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.dtype(), t.shape().to_vec(), t.data().to_vec()))
        .collect();
    edit(&mut tensors);
    meta(&mut m);
    let views: Vec<(String, TensorView<'_>)> =
        tensors.iter().map(|(n, d, s, b)| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap())).collect();
    safetensors::serialize(views, Some(m)).unwrap()
}

fn load_err(bytes: &[u8]) -> Error {
    Decoder::from_bytes(bytes).unwrap_err()
}

#[test]
fn the_fixture_rewritten_unchanged_loads() {
    let d = Decoder::from_bytes(&rewrite(|_| {}, |_| {})).unwrap();
    assert_eq!(d.classes(), 4);
    assert_eq!(d.info().class_to_action, vec![Some(0), Some(1), Some(2), Some(3)]);
    assert_eq!(d.action(4), None);
    assert!(d.info().confusion.is_some());
}

#[test]
fn missing_tensor() {
    let e = load_err(&rewrite(|t| t.retain(|x| x.0 != "bn3.running_var"), |_| {}));
    assert!(matches!(&e, Error::MissingTensor(n) if n == "bn3.running_var"), "{e}");
    let e = load_err(&rewrite(|t| t.retain(|x| x.0 != "conv3.weight.values"), |_| {}));
    assert!(matches!(&e, Error::MissingTensor(n) if n == "conv3.weight.values"), "{e}");
}

#[test]
fn mis_shaped_tensor() {
    let e = load_err(&rewrite(
        |t| {
            let b = t.iter_mut().find(|x| x.0 == "fc2.bias").unwrap();
            b.2 = vec![2, 2];
        },
        |_| {},
    ));
    assert!(
        matches!(&e, Error::TensorShape { name, got, .. } if name == "fc2.bias" && got == &vec![2, 2]),
        "{e}"
    );
    // values not matching the mask's popcount
    let e = load_err(&rewrite(
        |t| {
            let v = t.iter_mut().find(|x| x.0 == "fc1.weight.values").unwrap();
            v.3.truncate(v.3.len() - 4);
            v.2[0] -= 1;
        },
        |_| {},
    ));
    assert!(matches!(&e, Error::TensorShape { name, .. } if name == "fc1.weight.values"), "{e}");
}

#[test]
fn wrong_dtype_and_bad_weights() {
    let e = load_err(&rewrite(
        |t| {
            let b = t.iter_mut().find(|x| x.0 == "fc2.bias").unwrap();
            b.1 = Dtype::I32;
        },
        |_| {},
    ));
    assert!(matches!(&e, Error::TensorDtype { name, .. } if name == "fc2.bias"), "{e}");
    let e = load_err(&rewrite(
        |t| {
            let b = t.iter_mut().find(|x| x.0 == "theta").unwrap();
            b.3[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
        },
        |_| {},
    ));
    assert!(matches!(&e, Error::BadWeight { name, index: 2, .. } if name == "theta"), "{e}");
}

#[test]
fn unknown_version_and_bad_metadata() {
    let e = load_err(&rewrite(
        |_| {},
        |m| {
            m.insert("format_version".into(), "7".into());
        },
    ));
    assert!(matches!(&e, Error::UnknownVersion(v) if v == "7"), "{e}");
    let e = load_err(&rewrite(
        |_| {},
        |m| {
            m.insert("format".into(), "onnx".into());
        },
    ));
    assert!(matches!(e, Error::Metadata(_)));
    let e = load_err(&rewrite(
        |_| {},
        |m| {
            m.remove("config");
        },
    ));
    assert!(matches!(e, Error::Metadata(_)));
    let e = load_err(&rewrite(
        |_| {},
        |m| {
            let c = m["config"].replace("\"domain\": \"time\"", "\"domain\": \"wavelet\"");
            m.insert("config".into(), c);
        },
    ));
    assert!(matches!(&e, Error::Metadata(s) if s.contains("wavelet")), "{e}");
    assert!(matches!(load_err(b"not a model"), Error::Safetensors(_)));
    assert!(matches!(Decoder::load("/nonexistent/model.safetensors"), Err(Error::Io { .. })));
}

#[test]
fn bad_windows_and_batches() {
    let d = Decoder::from_bytes(&fixture("pruned.safetensors")).unwrap();
    assert!(matches!(d.predict(&[0.0; 255]), Err(Error::WindowLength { got: 255, expected: 256 })));
    let mut w = vec![1.0f32; 256];
    w[100] = f32::NEG_INFINITY;
    assert!(matches!(d.predict(&w), Err(Error::NonFinite { window: 0, index: 100, .. })));
    let mut batch = vec![1.0f32; 3 * 256];
    assert!(matches!(d.predict_batch(&batch[..700]), Err(Error::BatchLength { got: 700, window: 256 })));
    batch[2 * 256 + 5] = f32::NAN;
    assert!(matches!(d.predict_batch(&batch), Err(Error::NonFinite { window: 2, index: 5, .. })));
    assert_eq!(d.predict_batch(&[]).unwrap(), Vec::<usize>::new());
    let mut ws = d.workspace();
    let mut small = [0.0f32; 3];
    assert!(d.logits_with(&w[..256], &mut ws, &mut small).is_err());
}
