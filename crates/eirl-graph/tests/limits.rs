//! Hostile sizes and model files in eirl-graph: typed errors, never a panic or an abort.
#![expect(clippy::unwrap_used, reason = "test helpers unwrap the known-good fixture")]

use eirl_graph::{Decoder, Domain, Error, wnfg};
use std::path::PathBuf;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder/pruned.safetensors")
}

/// The fixture with class 3 mapped to `action`.
fn with_action(action: u64) -> Vec<u8> {
    let raw = std::fs::read(fixture()).unwrap();
    let n = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&raw[8..8 + n]).unwrap();
    let cfg_text = header["__metadata__"]["config"].as_str().unwrap().to_string();
    let mut cfg: serde_json::Value = serde_json::from_str(&cfg_text).unwrap();
    cfg["class_to_action"][3] = action.into();
    header["__metadata__"]["config"] = cfg.to_string().into();
    let text = header.to_string();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(&raw[8 + n..]);
    out
}

#[test]
fn class_to_action_outside_0_to_3_is_refused() {
    let e = Decoder::from_bytes(&with_action(9)).err().unwrap();
    assert!(matches!(e, Error::Metadata(_)), "{e:?}");
    assert!(e.to_string().contains("maps class 3 to action 9"), "{e}");
    assert_eq!(Decoder::from_bytes(&with_action(3)).unwrap().action(3), Some(3));
}

#[test]
fn too_large_inputs_are_typed_errors() {
    let e = wnfg(&vec![0.0; 1_000_000], 50_000, Domain::Time).unwrap_err();
    assert!(matches!(e, Error::TooLarge { what: "a WNFG graph", .. }), "{e:?}");
    assert!(wnfg(&[0.0; 256], 10, Domain::Time).is_ok());
    let dir = std::env::temp_dir().join(format!("eirl-graph-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.safetensors");
    std::fs::File::create(&big).unwrap().set_len(300 << 20).unwrap(); // sparse: no disk used
    let e = Decoder::load(&big).err().unwrap();
    assert!(matches!(e, Error::TooLarge { what: "a model file", .. }), "{e:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_class_may_move_nowhere() {
    let raw = std::fs::read(fixture()).unwrap();
    let n = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&raw[8..8 + n]).unwrap();
    let cfg_text = header["__metadata__"]["config"].as_str().unwrap().to_string();
    let mut cfg: serde_json::Value = serde_json::from_str(&cfg_text).unwrap();
    cfg["class_to_action"][3] = serde_json::Value::Null;
    header["__metadata__"]["config"] = cfg.to_string().into();
    let text = header.to_string();
    let mut bytes = (text.len() as u64).to_le_bytes().to_vec();
    bytes.extend_from_slice(text.as_bytes());
    bytes.extend_from_slice(&raw[8 + n..]);
    let d = Decoder::from_bytes(&bytes).unwrap();
    assert_eq!((d.action(2), d.action(3)), (Some(2), None));
}
