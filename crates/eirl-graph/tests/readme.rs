//! The Rust block of the repository's README is `examples/readme.rs`, character for character,
//! and it runs: this test compares the two and runs the example's `main` from the repository root
//! (where the README's relative model path resolves).

use std::path::Path;

#[path = "../examples/readme.rs"]
mod readme_example;

const EXAMPLE: &str = include_str!("../examples/readme.rs");

/// The body of every ```` ```rust ```` fenced block of `text`.
fn rust_blocks(text: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        match current.as_mut() {
            None if line.trim_end() == "```rust" => current = Some(String::new()),
            None => {}
            Some(_) if line.trim_end() == "```" => blocks.extend(current.take()),
            Some(block) => {
                block.push_str(line);
                block.push('\n');
            }
        }
    }
    blocks
}

#[test]
fn readme_rust_block_is_the_example_and_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let blocks = rust_blocks(&readme);
    assert_eq!(blocks.len(), 1, "README.md should hold exactly one ```rust block");
    assert_eq!(blocks[0], EXAMPLE, "the README's Rust block must equal crates/eirl-graph/examples/readme.rs");
    std::env::set_current_dir(&root).unwrap();
    readme_example::main().unwrap();
}
