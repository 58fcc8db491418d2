//! Majority-vote commands: votes = 1 is the plain channel, and the measured per-command accuracy
//! matches the exact plurality probability computed by enumeration.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{GridMap, GridWorld};
use eirl_irl::{
    Command, CommandChannel, ConfusionChannel, OperatorModel, PerfectChannel, ProtocolParams, Voting,
    simulate_operators,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A skewed 4-class confusion matrix (rows: true class).
const M: [f64; 16] = [
    0.55, 0.25, 0.15, 0.05, //
    0.20, 0.50, 0.20, 0.10, //
    0.10, 0.30, 0.45, 0.15, //
    0.30, 0.05, 0.05, 0.60,
];

/// Reference: the exact probability that `votes` i.i.d. draws from `row` elect class `target`,
/// ties broken by the earliest-drawn tied class, by enumerating all `C^votes` sequences.
fn plurality_exact(row: &[f64], target: usize, votes: usize) -> f64 {
    let c = row.len();
    let mut total = 0.0;
    let mut seq = vec![0usize; votes];
    for code in 0..c.pow(votes as u32) {
        let mut x = code;
        let mut p = 1.0;
        for s in seq.iter_mut() {
            *s = x % c;
            x /= c;
            p *= row[*s];
        }
        let mut counts = vec![0usize; c];
        seq.iter().for_each(|&s| counts[s] += 1);
        let best = *counts.iter().max().unwrap();
        let winner = *seq.iter().find(|&&s| counts[s] == best).unwrap();
        if winner == target {
            total += p;
        }
    }
    total
}

#[test]
fn one_vote_is_the_plain_channel() {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let params = ProtocolParams::default();
    let model = OperatorModel::default();
    let mut plain = ConfusionChannel::new(M.to_vec(), 4, None).unwrap();
    let mut voted = Voting::new(ConfusionChannel::new(M.to_vec(), 4, None).unwrap(), 1).unwrap();
    let a = simulate_operators(&world, &model, &mut plain, &params).unwrap();
    let b = simulate_operators(&world, &model, &mut voted, &params).unwrap();
    assert_eq!(a, b, "votes = 1: same seeds, same trajectories");
    assert!(b.trajectories.iter().flat_map(|t| &t.steps).all(|s| s.votes.is_none()));
    let mut perfect = Voting::new(PerfectChannel, 1).unwrap();
    let p = simulate_operators(&world, &model, &mut perfect, &params).unwrap();
    assert_eq!(p, simulate_operators(&world, &model, &mut PerfectChannel, &params).unwrap());
}

#[test]
fn accuracy_matches_the_exact_plurality_probability() {
    for votes in [1usize, 2, 3, 4, 5] {
        let mut ch = Voting::new(ConfusionChannel::new(M.to_vec(), 4, None).unwrap(), votes).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(votes as u64);
        let n = 40_000;
        for a in 0..4u8 {
            let hits = (0..n).filter(|_| ch.send(a, &mut rng).unwrap().executed == a).count();
            let measured = hits as f64 / n as f64;
            let exact =
                plurality_exact(&M[usize::from(a) * 4..usize::from(a) * 4 + 4], usize::from(a), votes);
            let se = (exact * (1.0 - exact) / n as f64).sqrt();
            assert!(
                (measured - exact).abs() < 5.0 * se + 1e-9,
                "votes {votes}, action {a}: measured {measured}, exact {exact}"
            );
        }
    }
    // Voting helps on this matrix: 5 votes beat 1 for every action.
    for a in 0..4 {
        let row = &M[a * 4..a * 4 + 4];
        assert!(plurality_exact(row, a, 5) > plurality_exact(row, a, 1));
    }
}

#[test]
fn records_votes_reproducibly_and_rejects_zero() {
    let mut ch = Voting::new(ConfusionChannel::new(M.to_vec(), 4, None).unwrap(), 5).unwrap();
    let draw = |ch: &mut Voting<ConfusionChannel>| {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        (0..50).map(|i| ch.send(i % 4, &mut rng).unwrap()).collect::<Vec<Command>>()
    };
    let a = draw(&mut ch);
    assert_eq!(a, draw(&mut ch), "seeded and reproducible");
    assert!(a.iter().all(|c| c.votes == 5 && c.decoded.is_some()));
    assert!(Voting::new(PerfectChannel, 0).is_err());
}

/// A fake decoder channel: scripted classes and logits, to check the logit tie-break.
struct Scripted {
    classes: Vec<u8>,
    logits: Vec<[f32; 3]>,
    i: usize,
}

impl CommandChannel for Scripted {
    fn send(&mut self, _intended: u8, _rng: &mut ChaCha8Rng) -> eirl_irl::Result<Command> {
        self.i += 1;
        let c = self.classes[self.i - 1];
        Ok(Command { executed: c, window: Some(100 + self.i as u64), decoded: Some(c), votes: 1 })
    }
    fn name(&self) -> &str {
        "scripted"
    }
    fn last_logits(&self) -> Option<&[f32]> {
        self.logits.get(self.i - 1).map(|l| &l[..])
    }
}

#[test]
fn ties_go_to_the_largest_summed_logit_else_the_earliest() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // Votes 0, 1, 1, 0: a tie; class 1 has the larger summed logit (7 against 2).
    let logits = vec![[1.0, 0.5, 0.0], [0.0, 3.0, 0.0], [0.0, 3.0, 0.0], [1.0, 0.5, 0.0]];
    let mut ch =
        Voting::new(Scripted { classes: vec![0, 1, 1, 0], logits: logits.clone(), i: 0 }, 4).unwrap();
    let cmd = ch.send(0, &mut rng).unwrap();
    assert_eq!((cmd.executed, cmd.decoded, cmd.window, cmd.votes), (1, Some(1), Some(101), 4));
    // Without logits: the earliest-decoded tied class (0).
    let mut ch = Voting::new(Scripted { classes: vec![0, 1, 1, 0], logits: vec![], i: 0 }, 4).unwrap();
    assert_eq!(ch.send(0, &mut rng).unwrap().executed, 0);
}

#[test]
fn confusion_accuracy_is_the_sequence_enumeration() {
    // `ConfusionChannel::accuracy` (multinomial counts) against every sequence of draws
    // (earliest-drawn ties), for 1..=5 votes.
    let ch = ConfusionChannel::new(M.to_vec(), 4, None).unwrap();
    for votes in 1..=5 {
        let acc = ch.accuracy(votes).unwrap();
        assert!(acc.exact);
        for a in 0..4 {
            let want = plurality_exact(&M[a * 4..(a + 1) * 4], a, votes);
            assert!((acc.per_action[a] - want).abs() < 1e-12, "votes {votes} action {a}: {acc:?} vs {want}");
            assert!(acc.lower[a] <= acc.per_action[a] + 1e-15 && acc.per_action[a] <= acc.upper[a] + 1e-15);
        }
        let mean = (0..4).map(|a| acc.per_action[a]).sum::<f64>() / 4.0;
        assert!((acc.overall - mean).abs() < 1e-15);
    }
}

#[test]
fn plurality_accuracy_with_two_classes_per_action_is_the_sequence_enumeration() {
    // Five classes, classes 1 and 4 both move DOWN: a command is right when the winning class is
    // either. Rows: class distributions per action (row of the first class of the action).
    let rows: [f64; 20] = [
        0.50, 0.10, 0.10, 0.10, 0.20, //
        0.10, 0.40, 0.10, 0.10, 0.30, //
        0.15, 0.15, 0.40, 0.15, 0.15, //
        0.05, 0.25, 0.05, 0.60, 0.05,
    ];
    let map = [0u8, 1, 2, 3, 1];
    for votes in 1..=5 {
        let acc = eirl_irl::plurality_accuracy(&rows, 5, &map, votes, true).unwrap();
        for a in 0..4 {
            let row = &rows[a * 5..(a + 1) * 5];
            let want: f64 =
                (0..5).filter(|&c| usize::from(map[c]) == a).map(|c| plurality_exact(row, c, votes)).sum();
            assert!(
                (acc.per_action[a] - want).abs() < 1e-12,
                "votes {votes} action {a}: {} vs {want}",
                acc.per_action[a]
            );
        }
        // Monte-Carlo of the channel itself (earliest ties), for one vote count.
        if votes == 3 {
            let m: Vec<f64> = (0..5)
                .flat_map(|c| {
                    // The channel's matrix: class c's row; classes 1 and 4 share DOWN's row.
                    let a = usize::from(map[c]);
                    rows[a * 5..(a + 1) * 5].to_vec()
                })
                .collect();
            let mut ch =
                Voting::new(ConfusionChannel::new(m, 5, Some(map.to_vec())).unwrap(), votes).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let n = 40_000;
            for a in 0..4u8 {
                let right = (0..n).filter(|_| ch.send(a, &mut rng).unwrap().executed == a).count();
                let p = acc.per_action[usize::from(a)];
                let got = right as f64 / n as f64;
                assert!(
                    (got - p).abs() < 5.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-3,
                    "{a}: {got} vs {p}"
                );
            }
        }
    }
    assert!(eirl_irl::plurality_accuracy(&rows, 5, &map, 0, true).is_err());
    assert!(eirl_irl::plurality_accuracy(&rows[..15], 5, &map, 3, true).is_err());
    let mut bad = rows;
    bad[0] = 0.9;
    assert!(eirl_irl::plurality_accuracy(&bad, 5, &map, 3, true).is_err());
    // Too many count vectors: a typed size error, not hours of enumeration.
    assert!(eirl_irl::plurality_accuracy(&rows, 5, &map, 60_000, true).is_err());
}
