//! Greedy policy extraction from a Q table.

/// The greedy policy of a row-major `S × 4` Q table: per state the action of largest `Q(s, a)`,
/// the **lowest action index among exact maxima** (so an all-zero row gives 0, LEFT). NaN entries
/// never win. A trailing partial row (length not a multiple of 4) is ignored.
///
/// # Examples
/// ```
/// let q = [0.0, 1.0, 1.0, -1.0, /* state 1 */ 0.0, 0.0, 0.0, 0.0];
/// assert_eq!(eirl_rl::greedy_policy(&q), vec![1, 0]);
/// ```
pub fn greedy_policy(q: &[f64]) -> Vec<u8> {
    q.chunks_exact(4).map(argmax4).map(|a| a as u8).collect()
}

/// The index of the largest of four values, lowest index on ties.
#[inline]
fn argmax4(row: &[f64]) -> usize {
    let mut best = 0;
    let mut v = row[0];
    for (a, &x) in row.iter().enumerate().skip(1) {
        if x > v || v.is_nan() {
            best = a;
            v = x;
        }
    }
    best
}
