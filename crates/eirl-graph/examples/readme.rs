//! Embedding the EIRL decoder: load a model, decode EEG windows into grid actions.

use eirl_graph::Decoder;

/// Decodes one window and a batch of two.
pub fn main() -> Result<(), eirl_graph::Error> {
    // A model exported by `eirl train-decoder` (here the small test fixture of this repository).
    let decoder = Decoder::load("tests/fixtures/decoder/pruned.safetensors")?;
    let n = decoder.window();
    // One window of n EEG samples (synthetic here; in an application, the latest samples).
    let window: Vec<f32> = (0..n).map(|t| (100.0 * (t as f32 * 0.3).sin()).round()).collect();
    let class = decoder.predict(&window)?;
    let name = &decoder.info().class_names[class];
    println!("class {class} ({name}) -> grid action {:?}", decoder.action(class));
    // Many windows at once (row-major, n samples each), decoded in parallel.
    let batch: Vec<f32> = window.iter().chain(window.iter().rev()).copied().collect();
    let classes = decoder.predict_batch(&batch)?;
    assert_eq!(classes.len(), 2);
    assert_eq!(classes[0], class);
    Ok(())
}
