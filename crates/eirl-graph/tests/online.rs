//! The online decoder against the offline one: a recording pushed in random chunk sizes gives
//! exactly the classes (and logits) of `predict_batch`/`logits_batch` on the windows ending at
//! N, N + hop, …; commands equal a brute-force plurality over consecutive runs of `votes`;
//! bad input is a typed error that leaves the decoder as it was.
#![expect(clippy::unwrap_used, reason = "test helpers fail loudly on a broken fixture")]

use std::path::PathBuf;
use std::sync::Arc;

use eirl_graph::{Decoder, Error, OnlineDecoder, plurality};
use proptest::prelude::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn decoders() -> Vec<(&'static str, Arc<Decoder>)> {
    let shipped = root().join("models/abcd-p0.6/decoder.safetensors");
    let mut out = vec![
        ("fixture pruned (time)", root().join("tests/fixtures/decoder/pruned.safetensors")),
        ("fixture freq", root().join("tests/fixtures/decoder/freq.safetensors")),
    ];
    if shipped.exists() {
        out.push(("shipped abcd-p0.6 (freq)", shipped));
    }
    out.into_iter().map(|(name, p)| (name, Arc::new(Decoder::load(p).unwrap()))).collect()
}

/// A Bonn recording when the data is present (`EIRL_BONN_DIR` or `../shared/data/bonn`), else an
/// integer random walk of Bonn-like scale and length (4097 samples).
fn recording(seed: u64) -> Vec<f32> {
    let dir = std::env::var_os("EIRL_BONN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data/bonn"));
    let path = dir.join("Z/Z001.txt");
    if let Ok(text) = std::fs::read_to_string(path) {
        return text.split_whitespace().map(|s| s.parse::<f32>().unwrap()).collect();
    }
    let mut s = seed.wrapping_add(12345);
    let mut v = 0.0f32;
    (0..4097)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            v += ((s >> 40) % 81) as f32 - 40.0;
            v
        })
        .collect()
}

/// The offline reference: the windows ending at N, N + hop, … ≤ len, their logits and classes.
fn offline(d: &Decoder, x: &[f32], hop: usize) -> (Vec<u64>, Vec<f32>, Vec<usize>) {
    let n = d.window();
    let ends: Vec<u64> = (n..=x.len()).step_by(hop).map(|e| e as u64).collect();
    let flat: Vec<f32> = ends.iter().flat_map(|&e| x[e as usize - n..e as usize].iter().copied()).collect();
    (ends, d.logits_batch(&flat).unwrap(), d.predict_batch(&flat).unwrap())
}

/// Plurality by brute force: for each class its count and summed logit; the largest count,
/// then the largest sum, then the first to appear.
fn brute_plurality(classes: &[usize], logits: &[Vec<f32>]) -> usize {
    let c = logits[0].len();
    let sum = |k: usize| logits.iter().map(|l| f64::from(l[k])).sum::<f64>();
    let count = |k: usize| classes.iter().filter(|&&x| x == k).count();
    let first = |k: usize| classes.iter().position(|&x| x == k).unwrap_or(usize::MAX);
    (0..c)
        .filter(|&k| count(k) > 0)
        .max_by(|&a, &b| {
            (count(a), sum(a)).partial_cmp(&(count(b), sum(b))).unwrap().then(first(b).cmp(&first(a)))
        })
        .unwrap()
}

fn check(d: &Arc<Decoder>, x: &[f32], hop: usize, votes: usize, chunks: &[usize]) {
    let (ends, logits, classes) = offline(d, x, hop);
    let c = d.classes();
    let mut online = OnlineDecoder::new(Arc::clone(d), hop, votes).unwrap();
    let mut got = Vec::new();
    let mut at = 0;
    let mut k = 0;
    while at < x.len() {
        let len = chunks[k % chunks.len()].min(x.len() - at);
        k += 1;
        got.extend(online.push(&x[at..at + len]).unwrap());
        at += len;
    }
    assert_eq!(got.len(), ends.len(), "decision count");
    assert_eq!(online.samples_seen(), x.len() as u64);
    for (i, dec) in got.iter().enumerate() {
        assert_eq!(dec.end, ends[i], "decision {i} end");
        assert_eq!(dec.index, i as u64);
        assert_eq!(dec.window_class, classes[i], "decision {i} class");
        let reference = &logits[i * c..(i + 1) * c];
        let scale = reference.iter().fold(1.0f32, |m, v| m.max(v.abs()));
        for (a, b) in dec.logits.iter().zip(reference) {
            assert!(
                (a - b).abs() <= 1e-5 * scale,
                "decision {i}: online {:?} offline {reference:?}",
                dec.logits
            );
        }
        if (i + 1) % votes == 0 {
            let run = i + 1 - votes..=i;
            let ls: Vec<Vec<f32>> = run.clone().map(|j| logits[j * c..(j + 1) * c].to_vec()).collect();
            assert_eq!(dec.command, Some(brute_plurality(&classes[run], &ls)), "decision {i} command");
        } else {
            assert_eq!(dec.command, None, "decision {i} completes no run of {votes}");
        }
    }
}

#[test]
fn whole_recording_in_one_chunk_and_sample_by_sample() {
    for (name, d) in decoders() {
        let x = recording(0);
        println!("{name}");
        check(&d, &x, 64, 1, &[x.len()]);
        check(&d, &x, 64, 3, &[1]);
        check(&d, &x, d.window(), 1, &[255, 257]);
        check(&d, &x[..d.window() + 200], 1, 2, &[70]);
    }
}

#[test]
fn first_decision_ends_at_the_window_then_every_hop() {
    let (_, d) = decoders().remove(0);
    let n = d.window();
    let mut online = OnlineDecoder::new(Arc::clone(&d), 64, 1).unwrap();
    let x = recording(1);
    assert!(online.push(&x[..n - 1]).unwrap().is_empty());
    let first = online.push(&x[n - 1..n]).unwrap();
    assert_eq!(first.iter().map(|d| d.end).collect::<Vec<_>>(), vec![n as u64]);
    assert!(online.push(&x[n..n + 63]).unwrap().is_empty());
    let second = online.push(&x[n + 63..n + 64 + 128]).unwrap();
    assert_eq!(
        second.iter().map(|d| d.end).collect::<Vec<_>>(),
        vec![n as u64 + 64, n as u64 + 128, n as u64 + 192]
    );
    assert!(
        second.iter().all(|d| d.command == Some(d.window_class)),
        "votes = 1: every decision is a command"
    );
    online.reset();
    assert_eq!((online.samples_seen(), online.next_end()), (0, n as u64));
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let (_, d) = decoders().remove(0);
    let n = d.window();
    for (hop, votes) in [(0, 1), (n + 1, 1), (64, 0), (64, eirl_graph::online::MAX_VOTES + 1)] {
        let e = OnlineDecoder::new(Arc::clone(&d), hop, votes).unwrap_err();
        assert!(matches!(e, Error::Setting { .. }), "{e}");
    }
    let x = recording(2);
    let mut clean = OnlineDecoder::new(Arc::clone(&d), 64, 2).unwrap();
    let mut hit = OnlineDecoder::new(Arc::clone(&d), 64, 2).unwrap();
    clean.push(&x[..300]).unwrap();
    hit.push(&x[..300]).unwrap();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut chunk = x[300..400].to_vec();
        chunk[17] = bad;
        match hit.push(&chunk).unwrap_err() {
            Error::NonFiniteSample { index, .. } => assert_eq!(index, 317),
            e => panic!("unexpected {e}"),
        }
        assert!(hit.push(&chunk).unwrap_err().to_string().contains("stream sample 317"));
    }
    assert_eq!(hit.samples_seen(), 300, "a refused chunk is not consumed");
    let strip = |v: Vec<eirl_graph::Decision>| -> Vec<_> {
        v.into_iter().map(|d| (d.end, d.index, d.window_class, d.logits, d.command)).collect()
    };
    assert_eq!(strip(hit.push(&x[300..]).unwrap()), strip(clean.push(&x[300..]).unwrap()));
}

#[test]
fn plurality_ties_go_to_the_summed_logit_then_the_earliest() {
    assert_eq!(plurality(&[], &[]), None);
    assert_eq!(plurality(&[3], &[0.0; 4]), Some(3));
    assert_eq!(plurality(&[0, 1, 1], &[9.0, 0.0]), Some(1));
    assert_eq!(plurality(&[0, 1], &[1.0, 2.0]), Some(1));
    assert_eq!(plurality(&[0, 1], &[2.0, 1.0]), Some(0));
    assert_eq!(plurality(&[1, 0], &[1.0, 1.0]), Some(1), "equal sums: the earliest");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    #[test]
    fn random_chunkings_give_the_offline_decisions(
        chunks in prop::collection::vec(1usize..600, 1..20),
        hop in 32usize..=256,
        votes in 1usize..6,
        seed in 0u64..1000,
    ) {
        let x = recording(seed);
        for (_, d) in decoders().iter().take(2) {
            check(d, &x[..2000], hop.min(d.window()), votes, &chunks);
        }
    }
}
