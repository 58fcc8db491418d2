//! Embedding the decoder in a Rust program: load the committed navigation decoder and turn one
//! EEG window into a grid action.
//!
//! `cargo run -p eirl-graph --example embed [model.safetensors]`

fn main() -> Result<(), eirl_graph::Error> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "models/abcd-p0.6/decoder.safetensors".into());
    let decoder = eirl_graph::Decoder::load(&path)?;
    // One window of N samples (here a synthetic sine; in an application, the latest EEG samples).
    let window: Vec<f32> = (0..decoder.window()).map(|t| (100.0 * (t as f32 * 0.3).sin()).round()).collect();
    let class = decoder.predict(&window)?;
    let info = decoder.info();
    println!("class {class} ({}) -> action {:?}", info.class_names[class], decoder.action(class));
    Ok(())
}
