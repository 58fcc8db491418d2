//! The exact transition model: for each `(s, a)` its few `(s', p)` pairs, stored flat (CSR).

use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::limits;
use crate::map::{Action, GridMap};
use rand::Rng;

/// The sparse exact transition model `T[s, a, s']`, the single source of truth of the dynamics.
///
/// Row `(s, a)` holds the distinct next states in ascending order with their probabilities,
/// which sum to 1. Terminal states (holes and goals) loop to themselves with probability 1.
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, GridMap, TransitionModel};
/// let map = GridMap::builtin("4x4").unwrap();
/// let m = TransitionModel::new(&map, &Dynamics::slippery(1.0 / 3.0, 0.2)).unwrap();
/// for s in 0..m.n_states() {
///     for a in 0..4 {
///         let total: f64 = m.row(s, a).1.iter().sum();
///         assert!((total - 1.0).abs() < 1e-12);
///     }
/// }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionModel {
    n_states: usize,
    /// Row `sa` is `offsets[sa]..offsets[sa + 1]`; `u32` halves them (the entry count is checked
    /// to fit before anything is allocated).
    offsets: Vec<u32>,
    next: Vec<u32>,
    prob: Vec<f64>,
}

/// The most entries a row can hold under `dynamics`: the intended move (or three under slip),
/// each followed by the cell itself and its four neighbours under wind (a slippery windy row
/// covers at most 11 distinct cells: the three move targets, the start cell and seven cells two
/// steps away).
fn row_bound(dynamics: &Dynamics) -> usize {
    match (dynamics.slippery, dynamics.wind > 0.0) {
        (false, false) => 1,
        (false, true) => 5,
        (true, false) => 3,
        (true, true) => 11,
    }
}

/// The index of the first cumulative probability above `u`: the number of partial sums
/// `p_0 + … + p_k ≤ u` for `k` below the last entry, counted without an early exit so that the
/// draw costs no branch misprediction (rows hold at most a few entries), so the count stays
/// inside the row whatever `u`. The partial sums are accumulated in row order, the same sums a
/// stored cumulative table would hold, so every draw lands where it always did.
#[inline]
fn cdf_index(prob: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    let mut i = 0;
    for &p in &prob[..prob.len().saturating_sub(1)] {
        acc += p;
        i += usize::from(u >= acc);
    }
    i
}

/// The moves action `a` makes under `dynamics`' slip (docs/method.md §6), as `(direction,
/// probability)`: without slip the intended move with probability 1 (and two empty entries);
/// with slip the moves `(a − 1) mod 4` with `(1 − q)/2`, `a` itself with `q` and `(a + 1) mod 4`
/// with `(1 − q)/2` (Gymnasium's order: the two perpendicular moves). Entries of probability 0 are
/// skipped by every caller.
#[inline]
fn slip_moves(dynamics: &Dynamics, a: Action) -> [(Action, f64); 3] {
    if dynamics.slippery {
        let (ai, fail) = (a as usize, (1.0 - dynamics.success_rate) / 2.0);
        [(Action::ALL[(ai + 3) % 4], fail), (a, dynamics.success_rate), (Action::ALL[(ai + 1) % 4], fail)]
    } else {
        [(a, 1.0), (a, 0.0), (a, 0.0)]
    }
}

/// Whether the wind can push an agent that moved to `s1`: wind is on and `s1` is neither a hole
/// nor a goal. When it can, it pushes with probability `p_w`, in one of the four directions
/// chosen uniformly (a push into the border stays put).
#[inline]
fn can_push(map: &GridMap, dynamics: &Dynamics, s1: usize) -> bool {
    dynamics.wind > 0.0 && !map.is_terminal(s1)
}

/// Appends the wind's push from `u` (where [`can_push`] holds) to `row`, each probability times
/// `scale`: `u` itself with `1 − p_w` (when below 1), each of its four neighbours with `p_w / 4` (a
/// push into the border stays put, so `u` may appear again); unsorted, unmerged.
#[inline]
fn push_row(map: &GridMap, dynamics: &Dynamics, u: usize, scale: f64, row: &mut Vec<(u32, f64)>) {
    if dynamics.wind < 1.0 {
        row.push((u as u32, scale * (1.0 - dynamics.wind)));
    }
    for e in Action::ALL {
        row.push((map.neighbor(u, e) as u32, scale * dynamics.wind / 4.0));
    }
}

/// Sorts `row` by next state and merges equal states (their probabilities added in the sorted
/// order); returns the merged length. The model's rows and the sampler's move rows both go
/// through it, so a wind-free row and the sampler's move row are the same numbers.
#[inline]
fn sort_merge(row: &mut [(u32, f64)]) -> usize {
    row.sort_unstable_by_key(|&(t, _)| t);
    let mut w = 0;
    for i in 0..row.len() {
        if w > 0 && row[w - 1].0 == row[i].0 {
            row[w - 1].1 += row[i].1;
        } else {
            row[w] = row[i];
            w += 1;
        }
    }
    w
}

/// As [`sort_merge`] for the sampler's move rows (at most three entries), by a sorting network:
/// the same ascending, merged row (equal next states may be added in another order only when all
/// three coincide, and a one-entry row is drawn without reading its probability), without the
/// general sort's cost on every step.
#[inline]
fn sort_merge_small(row: &mut [(u32, f64)]) -> usize {
    if let [x, y, z] = row {
        // A three-entry sorting network of conditional swaps (selects, not branches: the order
        // of the three targets changes with every random action).
        let cswap = |a: &mut (u32, f64), b: &mut (u32, f64)| {
            let swap = a.0 > b.0;
            let (lo, hi) = (if swap { *b } else { *a }, if swap { *a } else { *b });
            (*a, *b) = (lo, hi);
        };
        cswap(x, y);
        cswap(y, z);
        cswap(x, y);
    } else {
        for i in 1..row.len() {
            let mut j = i;
            while j > 0 && row[j - 1].0 > row[j].0 {
                row.swap(j - 1, j);
                j -= 1;
            }
        }
    }
    let mut w = 0;
    for i in 0..row.len() {
        if w > 0 && row[w - 1].0 == row[i].0 {
            row[w - 1].1 += row[i].1;
        } else {
            row[w] = row[i];
            w += 1;
        }
    }
    w
}

/// One move-then-push draw ([`Dynamics::sample_step`], [`GridWorld::sample_step`]).
///
/// [`GridWorld::sample_step`]: crate::GridWorld::sample_step
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    /// The state reached.
    pub next: usize,
    /// The cell the move (after any slip) reached, before the wind.
    pub moved: usize,
    /// The direction the wind pushed the agent from `moved` to `next`; `None` when no push moved
    /// it (no wind, no push drawn, a terminal cell, or a push into the border).
    pub push: Option<Action>,
}

impl Dynamics {
    /// Draws one step of `(s, a)` on `map` the way the world makes it: the move (with slip), then
    /// the wind's push — the law [`TransitionModel::new`] sums, drawn from `rng`, with the push
    /// that happened.
    ///
    /// Draws: one uniform `u` picks the move by inverse CDF over the move's row (the cells the
    /// slip can reach, ascending, as a wind-free model row); then, when the wind can push (wind on,
    /// the moved-to cell not terminal), one uniform decides a push (`< p_w`) and, on a push, an
    /// integer in `0..4` its direction. Without wind this is one uniform per step and the same
    /// draw as [`TransitionModel::sample`]. A terminal `s` stays put (one uniform still drawn, so
    /// the stream does not depend on where the agent is). Panics if `s >= map.n_states()` or
    /// `a >= 4`.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{Dynamics, GridMap};
    /// use rand::SeedableRng;
    /// let map = GridMap::builtin("8x8").unwrap();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    /// let t = Dynamics::windy(1.0).sample_step(&map, 9, 2, &mut rng); // RIGHT from (1, 1), always pushed
    /// assert_eq!(t.moved, 10);
    /// assert_eq!(t.push.is_some(), t.next != 10);
    /// ```
    #[inline]
    pub fn sample_step<R: Rng>(&self, map: &GridMap, s: usize, a: usize, rng: &mut R) -> Transition {
        draw(self, map, s, a, rng, None).0
    }
}

/// The move-then-push draw of [`Dynamics::sample_step`]. With `world = Some((model, intended))`
/// (the world's model of these dynamics and the intended move's cell, from
/// [`crate::GridWorld::sample_step`]) it takes two shortcuts that draw the same numbers: without
/// wind the model's row is the move row, so the move is the model's own draw (its probability
/// returned too); without slip the move is the intended one. Otherwise the probability is `None`.
#[inline]
pub(crate) fn draw<R: Rng>(
    dynamics: &Dynamics,
    map: &GridMap,
    s: usize,
    a: usize,
    rng: &mut R,
    world: Option<(&TransitionModel, usize)>,
) -> (Transition, Option<f64>) {
    let u: f64 = rng.random();
    if let Some((model, _)) = world
        && dynamics.wind == 0.0
    {
        let (next, p) = model.sample_with_prob(s, a, u);
        return (Transition { next, moved: next, push: None }, Some(p));
    }
    if map.is_terminal(s) {
        return (Transition { next: s, moved: s, push: None }, None);
    }
    let moved = match world {
        Some((_, intended)) if !dynamics.slippery => intended,
        _ => {
            let neighbors = map.neighbors(s);
            let mut row = [(0u32, 0.0f64); 3];
            let mut len = 0;
            for (b, pb) in slip_moves(dynamics, Action::ALL[a]) {
                if pb != 0.0 {
                    row[len] = (neighbors[b as usize] as u32, pb);
                    len += 1;
                }
            }
            let len = sort_merge_small(&mut row[..len]);
            let mut prob = [0.0; 3];
            for (p, &(_, q)) in prob.iter_mut().zip(&row[..len]) {
                *p = q;
            }
            row[cdf_index(&prob[..len], u)].0 as usize
        }
    };
    if can_push(map, dynamics, moved) && rng.random::<f64>() < dynamics.wind {
        let e = Action::ALL[rng.random_range(0..4)];
        let next = map.neighbor(moved, e);
        return (Transition { next, moved, push: (next != moved).then_some(e) }, None);
    }
    (Transition { next: moved, moved, push: None }, None)
}

impl TransitionModel {
    /// Builds the model of `map` under `dynamics`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the dynamics' probabilities are out of range;
    /// [`Error::ModelTooLarge`] before anything is allocated when the model's entries could not
    /// be indexed by `u32` (over 4·2³² entries: a map of about 10⁸ cells with slip and wind);
    /// [`Error::OutOfMemory`] when the model does not fit in memory.
    pub fn new(map: &GridMap, dynamics: &Dynamics) -> Result<Self> {
        dynamics.check()?;
        let n = map.n_states();
        limits::check_size("a map", n as u128, limits::MAX_CELLS)?;
        let bound = (n as u128) * 4 * row_bound(dynamics) as u128;
        if bound > u128::from(u32::MAX) {
            return Err(Error::ModelTooLarge {
                n_states: n,
                entries: bound,
                bytes: bound * 12 + (n as u128) * 16,
            });
        }
        let mut offsets = limits::try_vec("the transition model", n * 4 + 1)?;
        // The bound, trimmed at the end: a large allocation shrinks in place, while growing by
        // doubling would hold two copies at its peak.
        let mut next = limits::try_vec("the transition model", bound as usize)?;
        let mut prob = limits::try_vec("the transition model", bound as usize)?;
        offsets.push(0u32);
        let mut row: Vec<(u32, f64)> = Vec::with_capacity(16);
        for s in 0..n {
            for a in Action::ALL {
                row.clear();
                if map.is_terminal(s) {
                    row.push((s as u32, 1.0));
                } else {
                    for (b, pb) in slip_moves(dynamics, a) {
                        if pb == 0.0 {
                            continue;
                        }
                        let s1 = map.neighbor(s, b);
                        if !can_push(map, dynamics, s1) {
                            row.push((s1 as u32, pb));
                        } else {
                            push_row(map, dynamics, s1, pb, &mut row);
                        }
                    }
                    let w = sort_merge(&mut row);
                    row.truncate(w);
                }
                for &(t, p) in &row {
                    next.push(t);
                    prob.push(p);
                }
                offsets.push(next.len() as u32);
            }
        }
        next.shrink_to_fit();
        prob.shrink_to_fit();
        Ok(Self { n_states: n, offsets, next, prob })
    }

    /// Bytes held by the model: `16` per state for the row offsets and `12` per entry (a `u32`
    /// next state and an `f64` probability).
    pub fn bytes(&self) -> usize {
        self.offsets.capacity() * 4 + self.next.capacity() * 4 + self.prob.capacity() * 8
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of stored `(s, a, s')` entries.
    pub fn nnz(&self) -> usize {
        self.next.len()
    }

    /// The next states (ascending) and their probabilities for `(s, a)`.
    /// Panics if `s >= n_states()` or `a >= 4`.
    #[inline]
    pub fn row(&self, s: usize, a: usize) -> (&[u32], &[f64]) {
        let sa = s * 4 + a;
        let (lo, hi) = (self.offsets[sa] as usize, self.offsets[sa + 1] as usize);
        (&self.next[lo..hi], &self.prob[lo..hi])
    }

    /// The next state for `(s, a)` given a uniform draw `u ∈ [0, 1)` (inverse CDF over the row).
    #[inline]
    pub fn sample(&self, s: usize, a: usize, u: f64) -> usize {
        let (next, prob) = self.row(s, a);
        next[cdf_index(prob, u)] as usize
    }

    /// As [`TransitionModel::sample`], also returning the probability of the state drawn.
    #[inline]
    pub fn sample_with_prob(&self, s: usize, a: usize, u: f64) -> (usize, f64) {
        let (next, prob) = self.row(s, a);
        let i = cdf_index(prob, u);
        (next[i] as usize, prob[i])
    }

    /// The probability `T[s, a, s']`.
    #[inline]
    pub fn prob(&self, s: usize, a: usize, s_next: usize) -> f64 {
        let (next, prob) = self.row(s, a);
        // The row's states are distinct, so this sum is the one matching entry (or 0), taken
        // without a data-dependent exit.
        next.iter().zip(prob).map(|(&t, &p)| if t as usize == s_next { p } else { 0.0 }).sum()
    }

    /// The dense `S × 4 × S` matrix, row-major, for maps small enough to hold one.
    ///
    /// # Errors
    /// [`Error::TooLarge`] when it would exceed `limit_bytes`.
    pub fn to_dense(&self, limit_bytes: u128) -> Result<Vec<f64>> {
        let n = self.n_states;
        let bytes = (n as u128) * 4 * (n as u128) * 8;
        if bytes > limit_bytes {
            return Err(Error::TooLarge { n_states: n, bytes, limit: limit_bytes });
        }
        let mut dense = vec![0.0; n * 4 * n];
        for s in 0..n {
            for a in 0..4 {
                let (next, prob) = self.row(s, a);
                for (&t, &p) in next.iter().zip(prob) {
                    dense[(s * 4 + a) * n + t as usize] = p;
                }
            }
        }
        Ok(dense)
    }
}

/// The transition model in its two stages, `T[s, a, s'] = Σ_u M[s, a, u] · W[u, s']`: the move
/// (with slip) from `s` to a cell `u`, then the wind's push from `u` (docs/method.md §6).
///
/// The same law as [`TransitionModel`], built from the same rules (the slip's moves and where the
/// wind can push), stored as two small sparse matrices: `M` has at most 3 entries per `(s, a)` row
/// (1 without slip), `W` at most 5 per cell (1 where the wind cannot push: no wind, a hole or a
/// goal). A Bellman backup `Q = M (W (r + γ V))` through them reads 8 entries per state-action
/// pair on a slippery windy map where the flat model holds up to 11, and a quarter of that per
/// action without slip, since the wind's stage is shared by the four actions. Terminal states
/// loop to themselves in both stages. Row entries are ascending by column, duplicates merged.
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, FactoredModel, GridMap, TransitionModel};
/// let map = GridMap::builtin("8x8").unwrap();
/// let dynamics = Dynamics::slippery(0.8, 0.1);
/// let (flat, two) = (TransitionModel::new(&map, &dynamics).unwrap(), FactoredModel::new(&map, &dynamics).unwrap());
/// // T[9, RIGHT, s'] for every s', composed from the two stages.
/// let mut composed = vec![0.0; map.n_states()];
/// let (cells, pm) = two.moves(9, 2);
/// for (&u, &pu) in cells.iter().zip(pm) {
///     let (next, pw) = two.wind(u as usize);
///     for (&t, &p) in next.iter().zip(pw) {
///         composed[t as usize] += pu * p;
///     }
/// }
/// for t in 0..map.n_states() {
///     assert!((composed[t] - flat.prob(9, 2, t)).abs() < 1e-15);
/// }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FactoredModel {
    n_states: usize,
    move_offsets: Vec<u32>,
    move_cells: Vec<u32>,
    move_prob: Vec<f64>,
    wind_offsets: Vec<u32>,
    wind_next: Vec<u32>,
    wind_prob: Vec<f64>,
}

impl FactoredModel {
    /// Builds both stages of `map` under `dynamics`.
    ///
    /// # Errors
    /// As [`TransitionModel::new`].
    pub fn new(map: &GridMap, dynamics: &Dynamics) -> Result<Self> {
        dynamics.check()?;
        let n = map.n_states();
        limits::check_size("a map", n as u128, limits::MAX_CELLS)?;
        let move_bound = n * 4 * if dynamics.slippery { 3 } else { 1 };
        let wind_bound = n * if dynamics.wind > 0.0 { 5 } else { 1 };
        if (move_bound.max(wind_bound) as u128) > u128::from(u32::MAX) {
            return Err(Error::ModelTooLarge {
                n_states: n,
                entries: move_bound as u128 + wind_bound as u128,
                bytes: (move_bound + wind_bound) as u128 * 12 + (n as u128) * 20,
            });
        }
        let what = "the factored transition model";
        let mut move_offsets = limits::try_vec(what, n * 4 + 1)?;
        let mut move_cells = limits::try_vec(what, move_bound)?;
        let mut move_prob = limits::try_vec(what, move_bound)?;
        let mut wind_offsets = limits::try_vec(what, n + 1)?;
        let mut wind_next = limits::try_vec(what, wind_bound)?;
        let mut wind_prob = limits::try_vec(what, wind_bound)?;
        move_offsets.push(0u32);
        wind_offsets.push(0u32);
        let mut row: Vec<(u32, f64)> = Vec::with_capacity(8);
        for s in 0..n {
            for a in Action::ALL {
                row.clear();
                if map.is_terminal(s) {
                    row.push((s as u32, 1.0));
                } else {
                    for (b, pb) in slip_moves(dynamics, a) {
                        if pb != 0.0 {
                            row.push((map.neighbor(s, b) as u32, pb));
                        }
                    }
                    let w = sort_merge(&mut row);
                    row.truncate(w);
                }
                for &(t, p) in &row {
                    move_cells.push(t);
                    move_prob.push(p);
                }
                move_offsets.push(move_cells.len() as u32);
            }
            row.clear();
            if can_push(map, dynamics, s) {
                push_row(map, dynamics, s, 1.0, &mut row);
                let w = sort_merge(&mut row);
                row.truncate(w);
            } else {
                row.push((s as u32, 1.0));
            }
            for &(t, p) in &row {
                wind_next.push(t);
                wind_prob.push(p);
            }
            wind_offsets.push(wind_next.len() as u32);
        }
        move_cells.shrink_to_fit();
        move_prob.shrink_to_fit();
        wind_next.shrink_to_fit();
        wind_prob.shrink_to_fit();
        Ok(Self { n_states: n, move_offsets, move_cells, move_prob, wind_offsets, wind_next, wind_prob })
    }

    /// Number of states (and cells).
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// The move stage of `(s, a)`: the cells the move (with slip) reaches and their
    /// probabilities. Panics if `s >= n_states()` or `a >= 4`.
    #[inline]
    pub fn moves(&self, s: usize, a: usize) -> (&[u32], &[f64]) {
        let sa = s * 4 + a;
        let (lo, hi) = (self.move_offsets[sa] as usize, self.move_offsets[sa + 1] as usize);
        (&self.move_cells[lo..hi], &self.move_prob[lo..hi])
    }

    /// The wind stage of cell `u`: where the agent ends after the wind, and the probabilities.
    /// Panics if `u >= n_states()`.
    #[inline]
    pub fn wind(&self, u: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.wind_offsets[u] as usize, self.wind_offsets[u + 1] as usize);
        (&self.wind_next[lo..hi], &self.wind_prob[lo..hi])
    }

    /// Entries of the move stage and of the wind stage.
    pub fn nnz(&self) -> (usize, usize) {
        (self.move_cells.len(), self.wind_next.len())
    }

    /// Bytes held: 4 per offset, 12 per entry.
    pub fn bytes(&self) -> usize {
        (self.move_offsets.capacity() + self.wind_offsets.capacity()) * 4
            + (self.move_cells.capacity() + self.wind_next.capacity()) * 4
            + (self.move_prob.capacity() + self.wind_prob.capacity()) * 8
    }
}

#[cfg(test)]
mod factored_tests {
    use super::*;

    /// `M · W` is the flat model, row for row, on every dynamics and on maps with borders,
    /// holes and goals.
    #[test]
    fn composes_to_the_flat_model() {
        let maps = [
            GridMap::builtin("4x4").unwrap(),
            GridMap::builtin("8x8").unwrap(),
            GridMap::random(13, 0.7, 3).unwrap(),
        ];
        let dynamics = [
            Dynamics::default(),
            Dynamics::windy(0.1),
            Dynamics::windy(1.0),
            Dynamics::slippery(1.0 / 3.0, 0.0),
            Dynamics::slippery(0.8, 0.1),
            Dynamics::slippery(0.5, 1.0),
        ];
        for map in &maps {
            for d in &dynamics {
                let (flat, two) =
                    (TransitionModel::new(map, d).unwrap(), FactoredModel::new(map, d).unwrap());
                for s in 0..map.n_states() {
                    for a in 0..4 {
                        let mut dense = vec![0.0; map.n_states()];
                        let (cells, pm) = two.moves(s, a);
                        assert!(cells.windows(2).all(|w| w[0] < w[1]));
                        for (&u, &pu) in cells.iter().zip(pm) {
                            let (next, pw) = two.wind(u as usize);
                            assert!(next.windows(2).all(|x| x[0] < x[1]));
                            for (&t, &pt) in next.iter().zip(pw) {
                                dense[t as usize] += pu * pt;
                            }
                        }
                        let (next, prob) = flat.row(s, a);
                        let mut expect = vec![0.0; map.n_states()];
                        for (&t, &p) in next.iter().zip(prob) {
                            expect[t as usize] = p;
                        }
                        for t in 0..map.n_states() {
                            assert!((dense[t] - expect[t]).abs() < 1e-15, "{d:?} s {s} a {a} t {t}");
                        }
                    }
                }
            }
        }
    }
}
