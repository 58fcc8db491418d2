//! The decoder command channel (`eirl_irl::channel::decoder`, feature `decoder`) against
//! independent references: its exact accuracy against a brute force written here (every
//! (recording, offset) decoded and voted by this file's own plurality rule, every k-tuple of
//! windows for independent votes), and the channel's sends against that accuracy by Monte-Carlo.
#![allow(clippy::unwrap_used, reason = "tests unwrap known-good values")]
#![allow(clippy::needless_range_loop, reason = "per-action loops index several arrays alike")]

use std::sync::Arc;

use eirl_graph::Decoder;
use eirl_irl::channel::decoder::{DecoderChannel, DecoderPool, split_window_id, window_id};
use eirl_irl::{CommandChannel, Error, VoteMode, Voting};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const HOP: usize = 64;

fn decoder() -> Arc<Decoder> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder");
    Arc::new(Decoder::load(root.join("pruned.safetensors")).unwrap())
}

/// An AR(1) walk of integer steps (a fixed LCG): Bonn-like scale, varied decoded classes.
fn walk(seed: u64, len: usize, scale: f32) -> Vec<f32> {
    let (mut s, mut v) = (seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1, 0.0f32);
    (0..len)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            v = 0.97 * v + (((s >> 40) % 81) as f32 - 40.0) * scale;
            v
        })
        .collect()
}

/// Two recordings per class, of lengths that are not whole hops (ids 100 + i).
fn recordings() -> (Vec<Vec<f32>>, Vec<usize>, Vec<u64>) {
    let mut recs = Vec::new();
    let mut labels = Vec::new();
    for i in 0..8usize {
        let len = 256 + HOP * (2 + i % 5) + 17 * (i % 3);
        recs.push(walk(i as u64 + 1, len, [1.0, 5.0, 20.0, 80.0][i % 4]));
        labels.push(i % 4);
    }
    let ids = (0..8).map(|i| 100 + i).collect();
    (recs, labels, ids)
}

fn pool(seed: u64) -> Arc<DecoderPool> {
    let (recs, labels, ids) = recordings();
    Arc::new(DecoderPool::from_recordings(decoder(), recs, &labels, ids, seed, HOP).unwrap())
}

/// This file's own plurality rule: most votes, then the largest summed logit, then the first
/// decoded.
fn vote(classes: &[usize], logits: &[Vec<f32>]) -> usize {
    let c = logits[0].len();
    let mut count = vec![0usize; c];
    let mut sum = vec![0.0f64; c];
    for (k, &cl) in classes.iter().enumerate() {
        count[cl] += 1;
        for j in 0..c {
            sum[j] += f64::from(logits[k][j]);
        }
    }
    let best = *count.iter().max().unwrap();
    let mut winner: Option<usize> = None;
    for &cl in classes {
        if count[cl] == best {
            match winner {
                Some(w) if sum[cl] <= sum[w] => {}
                _ => winner = Some(cl),
            }
        }
    }
    winner.unwrap()
}

/// Every window of recording `r` (one per hop) with its class and logits.
fn decoded(d: &Decoder, rec: &[f32]) -> Vec<(usize, Vec<f32>)> {
    (0..=(rec.len() - 256) / HOP)
        .map(|j| {
            let w = &rec[j * HOP..j * HOP + 256];
            (d.predict(w).unwrap(), d.logits(w).unwrap())
        })
        .collect()
}

#[test]
fn consecutive_accuracy_is_the_brute_force_over_every_recording_and_offset() {
    let d = decoder();
    let (recs, labels, _) = recordings();
    let windows: Vec<_> = recs.iter().map(|r| decoded(&d, r)).collect();
    let mut distinct = std::collections::BTreeSet::new();
    windows.iter().flatten().for_each(|w| {
        distinct.insert(w.0);
    });
    assert!(distinct.len() >= 3, "the pool must decode to several classes: {distinct:?}");
    for k in [1usize, 2, 3, 4] {
        let mut ch = DecoderChannel::new(pool(0), k, VoteMode::Consecutive).unwrap();
        let acc = ch.accuracy(None).unwrap();
        let mut want = [0.0f64; 4];
        for (a, w) in want.iter_mut().enumerate() {
            let mut per_rec = Vec::new();
            for (r, rec) in recs.iter().enumerate() {
                if d.action(labels[r]) != Some(a) || rec.len() < 256 + (k - 1) * HOP {
                    continue;
                }
                let offsets = (rec.len() - 256 - (k - 1) * HOP) / HOP + 1;
                let mut right = 0;
                for t in 0..offsets {
                    let cls: Vec<usize> = (0..k).map(|v| windows[r][t + v].0).collect();
                    let lg: Vec<Vec<f32>> = (0..k).map(|v| windows[r][t + v].1.clone()).collect();
                    right += usize::from(d.action(vote(&cls, &lg)) == Some(a));
                }
                per_rec.push(right as f64 / offsets as f64);
            }
            *w = per_rec.iter().sum::<f64>() / per_rec.len() as f64;
        }
        for a in 0..4 {
            assert!((acc.per_action[a] - want[a]).abs() < 1e-12, "k={k} a={a}: {acc:?} vs {want:?}");
            assert_eq!(acc.lower[a], acc.per_action[a]);
            assert_eq!(acc.upper[a], acc.per_action[a]);
        }
        assert!((acc.overall - want.iter().sum::<f64>() / 4.0).abs() < 1e-12);
        assert!(acc.exact);
        assert_eq!((acc.votes, acc.mode), (k, VoteMode::Consecutive));
        // Asked of a channel with other votes (sharing its cache): the same numbers.
        let mut one = DecoderChannel::new(pool(0), 1, VoteMode::Consecutive).unwrap();
        one.send(0, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_eq!(one.accuracy(Some(k)).unwrap(), acc);
        assert_eq!(one.votes(), 1);
    }
}

#[test]
fn consecutive_sends_pick_uniformly_and_match_the_exact_accuracy() {
    let (recs, labels, ids) = recordings();
    let d = decoder();
    let k = 3;
    let mut ch = DecoderChannel::new(pool(7), k, VoteMode::Consecutive).unwrap();
    let acc = ch.accuracy(None).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 20_000usize;
    for a in 0..4u8 {
        let mut right = 0usize;
        let mut per_rec = std::collections::BTreeMap::<u64, usize>::new();
        for _ in 0..n {
            let cmd = ch.send(a, &mut rng).unwrap();
            assert_eq!(cmd.votes, 3);
            right += usize::from(cmd.executed == a);
            let (id, t) = split_window_id(cmd.window.unwrap());
            let r = ids.iter().position(|&x| x == id).unwrap();
            assert_eq!(d.action(labels[r]), Some(usize::from(a)), "recording of another action");
            assert_eq!(t % HOP, 0);
            assert!(t + 256 + (k - 1) * HOP <= recs[r].len(), "window past the recording's end");
            *per_rec.entry(id).or_default() += 1;
        }
        let p = acc.per_action[usize::from(a)];
        let sd = (p * (1.0 - p) / n as f64).sqrt();
        let got = right as f64 / n as f64;
        assert!((got - p).abs() <= 5.0 * sd + 1e-3, "action {a}: Monte-Carlo {got} vs exact {p}");
        // Two recordings per action, each picked half the time.
        assert_eq!(per_rec.len(), 2);
        for (&id, &c) in &per_rec {
            let f = c as f64 / n as f64;
            assert!((f - 0.5).abs() < 5.0 * (0.25 / n as f64).sqrt(), "recording {id}: {f}");
        }
    }
}

/// Brute force over every k-tuple of picks of one action: (P(sure win), P(tie-split win),
/// P(win or tie), P(the channel's logit rule wins)).
fn tuples(a: usize, k: usize, units: &[(f64, usize, Vec<f32>)], d: &Decoder) -> [f64; 4] {
    let n = units.len();
    let mut out = [0.0; 4];
    let mut idx = vec![0usize; k];
    loop {
        let p: f64 = idx.iter().map(|&i| units[i].0).product();
        let cls: Vec<usize> = idx.iter().map(|&i| units[i].1).collect();
        let lg: Vec<Vec<f32>> = idx.iter().map(|&i| units[i].2.clone()).collect();
        let mut count = vec![0usize; d.classes()];
        cls.iter().for_each(|&c| count[c] += 1);
        let best = *count.iter().max().unwrap();
        let tied: Vec<usize> = (0..d.classes()).filter(|&c| count[c] == best).collect();
        let hits = tied.iter().filter(|&&c| d.action(c) == Some(a)).count();
        out[0] += if hits == tied.len() { p } else { 0.0 };
        out[1] += p * hits as f64 / tied.len() as f64;
        out[2] += if hits > 0 { p } else { 0.0 };
        out[3] += if d.action(vote(&cls, &lg)) == Some(a) { p } else { 0.0 };
        // Next tuple.
        let mut i = 0;
        while i < k {
            idx[i] += 1;
            if idx[i] < n {
                break;
            }
            idx[i] = 0;
            i += 1;
        }
        if i == k {
            return out;
        }
    }
}

#[test]
fn independent_accuracy_is_the_brute_force_over_every_tuple_and_bounds_the_channel() {
    let d = decoder();
    let (recs, labels, _) = recordings();
    // Per action: every window with its pick probability (recording, then offset, uniform).
    let mut units: Vec<Vec<(f64, usize, Vec<f32>)>> = vec![Vec::new(); 4];
    for a in 0..4 {
        let mine: Vec<usize> = (0..recs.len()).filter(|&r| d.action(labels[r]) == Some(a)).collect();
        for &r in &mine {
            let w = decoded(&d, &recs[r]);
            let p = 1.0 / (mine.len() * w.len()) as f64;
            units[a].extend(w.into_iter().map(|(c, l)| (p, c, l)));
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for k in [1usize, 2, 3] {
        let mut ch = DecoderChannel::new(pool(3), k, VoteMode::Independent).unwrap();
        let acc = ch.accuracy(None).unwrap();
        assert_eq!(acc.mode, VoteMode::Independent);
        for a in 0..4 {
            let [lower, split, upper, logit_rule] = tuples(a, k, &units[a], &d);
            assert!((acc.lower[a] - lower).abs() < 1e-12, "k={k} a={a}: lower {} vs {lower}", acc.lower[a]);
            assert!(
                (acc.per_action[a] - split).abs() < 1e-12,
                "k={k} a={a}: {} vs {split}",
                acc.per_action[a]
            );
            assert!((acc.upper[a] - upper).abs() < 1e-12, "k={k} a={a}: upper {} vs {upper}", acc.upper[a]);
            assert!(lower - 1e-12 <= logit_rule && logit_rule <= upper + 1e-12);
            // The channel itself, by Monte-Carlo, against its exact accuracy (the logit rule).
            let n = 20_000;
            let right = (0..n).filter(|_| ch.send(a as u8, &mut rng).unwrap().executed == a as u8).count();
            let sd = (logit_rule * (1.0 - logit_rule) / n as f64).sqrt();
            let got = right as f64 / n as f64;
            assert!((got - logit_rule).abs() <= 5.0 * sd + 1e-3, "k={k} a={a}: {got} vs {logit_rule}");
        }
        if k == 1 {
            assert!(acc.exact && acc.lower == acc.upper);
        }
    }
}

#[test]
fn a_window_pool_votes_as_voting_over_one_window_picks() {
    // The pre-recordings channel: Voting over a one-window channel; the new channel's own vote
    // must give the same commands from the same stream.
    let d = decoder();
    let (recs, labels, _) = recordings();
    let mut windows = Vec::new();
    let mut wl = Vec::new();
    for (r, rec) in recs.iter().enumerate() {
        for j in 0..=(rec.len() - 256) / HOP {
            windows.extend_from_slice(&rec[j * HOP..j * HOP + 256]);
            wl.push(labels[r]);
        }
    }
    let ids: Vec<u64> = (0..wl.len() as u64).map(|i| 1000 + 3 * i).collect();
    let pool = Arc::new(DecoderPool::from_windows(d, windows, &wl, Some(ids.clone()), 9).unwrap());
    for k in [1usize, 2, 4, 5] {
        let mut own = DecoderChannel::new(Arc::clone(&pool), k, VoteMode::Independent).unwrap();
        let mut wrapped =
            Voting::new(DecoderChannel::new(Arc::clone(&pool), 1, VoteMode::Independent).unwrap(), k)
                .unwrap();
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(2), ChaCha8Rng::seed_from_u64(2));
        for i in 0..500 {
            let a = (i % 4) as u8;
            let (x, y) = (own.send(a, &mut r1).unwrap(), wrapped.send(a, &mut r2).unwrap());
            assert_eq!(x, y, "k={k} send {i}");
            assert!(ids.contains(&x.window.unwrap()));
        }
    }
    // No consecutive windows in a window pool.
    assert!(matches!(
        DecoderChannel::new(Arc::clone(&pool), 3, VoteMode::Consecutive),
        Err(Error::BadChannel { .. })
    ));
    assert!(DecoderChannel::new(pool, 1, VoteMode::Consecutive).is_ok());
}

#[test]
fn window_ids_hold_the_recording_and_the_start() {
    for (id, t) in [(0u64, 0usize), (7, 64), (u32::MAX as u64, u32::MAX as usize), (123_456, 4032)] {
        assert_eq!(split_window_id(window_id(id, t)), (id, t));
    }
}

#[test]
fn bad_pools_and_channels_are_typed_errors() {
    let d = decoder();
    let (recs, labels, ids) = recordings();
    let from = |recs: Vec<Vec<f32>>, labels: &[usize], ids: Vec<u64>, hop| {
        DecoderPool::from_recordings(Arc::clone(&d), recs, labels, ids, 0, hop)
    };
    let bad_channel = |r: Result<DecoderPool, Error>| matches!(r, Err(Error::BadChannel { .. }));
    let bad_window = |r: Result<DecoderPool, Error>| matches!(r, Err(Error::BadWindow { .. }));
    assert!(bad_channel(from(recs.clone(), &labels, ids.clone(), 0)), "hop 0");
    assert!(bad_channel(from(recs.clone(), &labels[..7], ids.clone(), HOP)), "labels");
    assert!(bad_channel(from(recs.clone(), &labels, ids[..7].to_vec(), HOP)), "ids");
    let mut l = labels.clone();
    l[0] = 4;
    assert!(bad_channel(from(recs.clone(), &l, ids.clone(), HOP)), "label out of range");
    let mut short = recs.clone();
    short[3].truncate(255);
    assert!(bad_window(from(short, &labels, ids.clone(), HOP)), "short recording");
    let mut nan = recs.clone();
    nan[2][300] = f32::NAN;
    assert!(bad_window(from(nan, &labels, ids.clone(), HOP)), "NaN sample");
    let mut inf = recs.clone();
    inf[5][0] = f32::INFINITY;
    assert!(bad_window(from(inf, &labels, ids.clone(), HOP)), "infinite sample");
    let no_three: Vec<usize> = labels.iter().map(|&c| if c == 3 { 2 } else { c }).collect();
    let e = from(recs.clone(), &no_three, ids.clone(), HOP).unwrap_err();
    assert!(e.to_string().contains("action 3"), "{e}");
    let mut big = ids.clone();
    big[0] = 1 << 32;
    assert!(bad_channel(from(recs.clone(), &labels, big, HOP)), "id of 2^32");
    let pool = Arc::new(from(recs, &labels, ids, HOP).unwrap());
    assert!(matches!(
        DecoderChannel::new(Arc::clone(&pool), 0, VoteMode::Consecutive),
        Err(Error::BadChannel { .. })
    ));
    // The longest recording has 6 hops past one window: 8 consecutive windows fit none.
    let e = DecoderChannel::new(Arc::clone(&pool), 8, VoteMode::Consecutive).unwrap_err();
    assert!(e.to_string().contains("consecutive windows"), "{e}");
    assert!(DecoderChannel::new(Arc::clone(&pool), 8, VoteMode::Independent).is_ok());
    assert!(matches!("sideways".parse::<VoteMode>(), Err(Error::BadChannel { .. })));
    let mut ch = DecoderChannel::new(pool, 1, VoteMode::Consecutive).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    assert!(matches!(ch.send(4, &mut rng), Err(Error::BadChannel { .. })));
    // Windows of the wrong length.
    assert!(matches!(
        DecoderPool::from_windows(Arc::clone(&d), vec![0.0; 300], &[0], None, 0),
        Err(Error::BadWindow { .. })
    ));
}
