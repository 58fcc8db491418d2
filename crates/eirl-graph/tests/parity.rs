//! Rust-vs-torch parity on the committed fixture (`tests/fixtures/decoder`, made by its
//! `make_fixture.py`): the decoder's logits equal torch's eval-mode logits within 1e-4, relative to
//! the largest logit magnitude of the window; on synthetic windows always, and on real Bonn windows
//! when the data is present (`EIRL_BONN_DIR` or `../shared/data/bonn`).
#![expect(clippy::unwrap_used, reason = "test helpers fail loudly on a broken fixture")]

use std::path::PathBuf;

use eirl_graph::Decoder;
use safetensors::SafeTensors;

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder")
}

fn bonn_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("EIRL_BONN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/bonn"));
    dir.is_dir().then_some(dir)
}

fn floats(st: &SafeTensors<'_>, name: &str) -> (Vec<usize>, Vec<f32>) {
    let t = st.tensor(name).unwrap();
    let v = t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    (t.shape().to_vec(), v)
}

/// Asserts |rust − torch| ≤ 1e-4 · max(1, max |torch|) per window; returns the worst ratio.
fn assert_close(rust: &[f32], torch: &[f32], classes: usize, what: &str) -> f64 {
    let mut worst = 0.0f64;
    for (w, (r, t)) in rust.chunks(classes).zip(torch.chunks(classes)).enumerate() {
        let scale = t.iter().fold(1.0f32, |m, v| m.max(v.abs())) as f64;
        for (a, b) in r.iter().zip(t) {
            let rel = f64::from((a - b).abs()) / scale;
            worst = worst.max(rel);
            assert!(rel <= 1e-4, "{what} window {w}: rust {r:?} torch {t:?} (relative error {rel:e})");
        }
    }
    worst
}

fn bonn_windows(window: usize) -> Option<Vec<f32>> {
    let dir = bonn_dir()?;
    let bytes = std::fs::read(fixture_dir().join("expected.safetensors")).unwrap();
    let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
    let list = meta.metadata().as_ref().unwrap().get("bonn_windows").unwrap().clone();
    let list: Vec<(String, usize, usize)> = serde_json::from_str(&list).unwrap();
    let mut out = Vec::new();
    for (folder, number, index) in list {
        let ext = if folder == "N" { "TXT" } else { "txt" };
        let text =
            std::fs::read_to_string(dir.join(&folder).join(format!("{folder}{number:03}.{ext}"))).unwrap();
        let samples: Vec<f32> = text.split_whitespace().map(|s| s.parse::<i32>().unwrap() as f32).collect();
        out.extend_from_slice(&samples[index * 256..index * 256 + window]);
    }
    Some(out)
}

fn check_model(name: &str) {
    let bytes = std::fs::read(fixture_dir().join("expected.safetensors")).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let decoder = Decoder::load(fixture_dir().join(format!("{name}.safetensors"))).unwrap();
    let c = decoder.classes();
    let (shape, inputs) = floats(&st, &format!("{name}.inputs"));
    assert_eq!(shape[1], decoder.window());
    let (_, expected) = floats(&st, &format!("{name}.logits"));
    let batch = decoder.logits_batch(&inputs).unwrap();
    let worst = assert_close(&batch, &expected, c, name);
    let single: Vec<f32> = inputs.chunks(decoder.window()).flat_map(|w| decoder.logits(w).unwrap()).collect();
    assert_eq!(single, batch, "single and batch forward differ");
    eprintln!("{name}: synthetic windows, worst relative error {worst:e}");
    match (bonn_windows(decoder.window()), st.tensor(&format!("{name}.bonn_logits"))) {
        (Some(real), Ok(_)) => {
            let (_, expected) = floats(&st, &format!("{name}.bonn_logits"));
            let worst = assert_close(&decoder.logits_batch(&real).unwrap(), &expected, c, name);
            eprintln!("{name}: real Bonn windows, worst relative error {worst:e}");
        }
        _ => eprintln!("skipping the real-window parity of {name}: Bonn data (EIRL_BONN_DIR) absent"),
    }
}

#[test]
fn dense_model_matches_torch() {
    check_model("dense");
}

#[test]
fn pruned_model_matches_torch() {
    check_model("pruned");
    let d = Decoder::load(fixture_dir().join("pruned.safetensors")).unwrap();
    let (nz, total) = d.nonzero_weights();
    let share = nz as f64 / total as f64;
    assert!((share - 0.4).abs() < 1e-3, "pruned share {share}");
}

#[test]
fn frequency_domain_standardised_model_matches_torch() {
    check_model("freq");
}
