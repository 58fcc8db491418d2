//! The move-then-push sampler against the exact model: its draws of `s'` follow `T[s, a, ·]`
//! (chi-square per row, seeded), its moves follow the wind-free model, its pushes the wind's law,
//! and without wind it is the model's own inverse-CDF draw, step for step.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld, TransitionModel, WorldParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn world(name: &str, dynamics: Dynamics) -> GridWorld {
    GridWorld::new(GridMap::builtin(name).unwrap(), WorldParams { dynamics, ..Default::default() }).unwrap()
}

/// The chi-square statistic of `counts` (indexed by state) against the model row `(next, prob)`
/// over `n` draws, and its degrees of freedom; panics on a draw outside the row.
fn chi2(counts: &[u32], next: &[u32], prob: &[f64], n: u32) -> (f64, usize) {
    let in_row: u32 = next.iter().map(|&t| counts[t as usize]).sum();
    assert_eq!(in_row, n, "a draw landed outside the model's row {next:?}");
    let n = f64::from(n);
    let stat =
        next.iter().zip(prob).map(|(&t, &p)| (f64::from(counts[t as usize]) - n * p).powi(2) / (n * p)).sum();
    (stat, next.len().saturating_sub(1))
}

/// Generous bound (false alarm far below 1e-6 per row): mean + 8 standard deviations + 4.
fn chi2_ok(stat: f64, dof: usize) -> bool {
    stat <= dof as f64 + 8.0 * (2.0 * dof as f64).sqrt() + 4.0
}

/// Every `(s, a)` of `world`, `draws` samples each: next states against the model's row, moves
/// against the wind-free model's row, pushes consistent (`next` is `moved`'s neighbour in the push
/// direction) and as frequent as the wind's law says.
fn sampler_agrees_with_the_model(world: &GridWorld, draws: u32, seed: u64) {
    let map = world.map();
    let (model, n) = (world.model(), world.n_states());
    let calm = TransitionModel::new(map, &Dynamics { wind: 0.0, ..*world.dynamics() }).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut total, mut dof_total) = (0.0, 0usize);
    for s in 0..n {
        for a in 0..4 {
            let (mut next_counts, mut moved_counts) = (vec![0u32; n], vec![0u32; n]);
            let mut pushes = 0u32;
            for _ in 0..draws {
                let t = world.sample_step(s, a, &mut rng);
                next_counts[t.next] += 1;
                moved_counts[t.moved] += 1;
                match t.push {
                    Some(e) => {
                        pushes += 1;
                        assert_eq!(map.neighbor(t.moved, e), t.next);
                        assert_ne!(t.next, t.moved);
                    }
                    None => assert_eq!(t.next, t.moved),
                }
            }
            let (next, prob) = model.row(s, a);
            let (stat, dof) = chi2(&next_counts, next, prob, draws);
            assert!(chi2_ok(stat, dof), "({s}, {a}): chi2 {stat} with {dof} dof against the model");
            total += stat;
            dof_total += dof;
            let (mnext, mprob) = calm.row(s, a);
            let (stat, dof) = chi2(&moved_counts, mnext, mprob, draws);
            assert!(chi2_ok(stat, dof), "({s}, {a}): moves chi2 {stat} with {dof} dof");
            // P(an effective push) = Σ_moves p(s1) · p_w · (neighbours of s1 other than s1) / 4.
            let p_push: f64 = mnext
                .iter()
                .zip(mprob)
                .filter(|&(&s1, _)| !map.is_terminal(s1 as usize))
                .map(|(&s1, &p)| {
                    let away =
                        Action::ALL.iter().filter(|&&e| map.neighbor(s1 as usize, e) != s1 as usize).count();
                    p * world.dynamics().wind * away as f64 / 4.0
                })
                .sum();
            let (nd, c) = (f64::from(draws), f64::from(pushes));
            let sigma = (nd * p_push * (1.0 - p_push)).sqrt();
            assert!(
                (c - nd * p_push).abs() <= 6.0 * sigma + 1.0,
                "({s}, {a}): {c} pushes of {nd}, p = {p_push}"
            );
        }
    }
    assert!(dof_total > 0 && chi2_ok(total, dof_total), "all rows: chi2 {total} with {dof_total} dof");
}

#[test]
fn draws_follow_the_model_under_wind() {
    sampler_agrees_with_the_model(&world("8x8", Dynamics::windy(0.3)), 4000, 1);
}

#[test]
fn draws_follow_the_model_under_slip_and_wind() {
    sampler_agrees_with_the_model(&world("8x8", Dynamics::slippery(1.0 / 3.0, 0.2)), 4000, 2);
    sampler_agrees_with_the_model(&world("4x4", Dynamics::slippery(0.8, 1.0)), 8000, 3);
}

#[test]
fn draws_follow_the_model_under_slip_alone() {
    sampler_agrees_with_the_model(&world("4x4", Dynamics::slippery(0.6, 0.0)), 8000, 4);
}

#[test]
fn without_wind_it_is_the_models_own_draw() {
    for dynamics in [Dynamics::default(), Dynamics::slippery(1.0 / 3.0, 0.0), Dynamics::slippery(0.7, 0.0)] {
        let w = world("8x8", dynamics);
        let (mut a_rng, mut b_rng) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
        for i in 0..20_000usize {
            let (s, a) = (i % w.n_states(), (i / 7) % 4);
            // the reference path (no model): its move row is the wind-free model's row
            let t = w.dynamics().sample_step(w.map(), s, a, &mut a_rng);
            assert_eq!(t.next, w.model().sample(s, a, b_rng.random()), "draw {i} at ({s}, {a})");
            assert_eq!((t.moved, t.push), (t.next, None));
        }
    }
}

#[test]
fn the_worlds_shortcuts_draw_what_the_reference_draws() {
    // GridWorld::sample_step uses the model's row without wind and the intended-move table
    // without slip; the same stream must give the same transitions as Dynamics::sample_step
    for dynamics in [
        Dynamics::default(),
        Dynamics::windy(0.3),
        Dynamics::windy(1.0),
        Dynamics::slippery(1.0 / 3.0, 0.0),
        Dynamics::slippery(1.0 / 3.0, 0.2),
        Dynamics::slippery(0.8, 1.0),
    ] {
        let w = world("8x8", dynamics);
        let (mut a_rng, mut b_rng) = (ChaCha8Rng::seed_from_u64(11), ChaCha8Rng::seed_from_u64(11));
        for i in 0..20_000usize {
            let (s, a) = ((i * 7) % w.n_states(), (i / 3) % 4);
            let fast = w.sample_step(s, a, &mut a_rng);
            assert_eq!(
                fast,
                dynamics.sample_step(w.map(), s, a, &mut b_rng),
                "{dynamics:?}: draw {i} at ({s}, {a})"
            );
        }
    }
}

#[test]
fn terminal_cells_stay_put_and_take_one_draw() {
    let w = world("4x4", Dynamics::slippery(0.5, 1.0));
    let hole = (0..w.n_states()).find(|&s| w.map().is_terminal(s)).unwrap();
    let (mut a_rng, mut b_rng) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
    for a in 0..4 {
        let t = w.sample_step(hole, a, &mut a_rng);
        assert_eq!((t.next, t.moved, t.push), (hole, hole, None));
        let _: f64 = b_rng.random();
    }
    assert_eq!(a_rng.random::<u64>(), b_rng.random::<u64>(), "a terminal step must take exactly one draw");
}
