//! Summaries over maps: means with 95 % Student-t intervals, paired differences, and the
//! benchmark's targets checked on the run's own numbers.

use super::{MapReport, MethodReport};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;

/// A mean with its 95 % confidence interval `mean ± t_{0.975, n−1} · sd / √n` (`lo = hi = mean`
/// when `n < 2`; all `NaN`-free: an empty sample gives `n = 0` and `mean = None`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Sample size.
    pub n: usize,
    /// Mean (`None` for an empty sample).
    pub mean: Option<f64>,
    /// Lower end.
    pub lo: Option<f64>,
    /// Upper end.
    pub hi: Option<f64>,
}

impl Interval {
    /// The interval of `xs`.
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len();
        if n == 0 {
            return Self { n, mean: None, lo: None, hi: None };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Self { n, mean: Some(mean), lo: Some(mean), hi: Some(mean) };
        }
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).map_or(1.96, |d| d.inverse_cdf(0.975));
        let half = t * (var / n as f64).sqrt();
        Self { n, mean: Some(mean), lo: Some(mean - half), hi: Some(mean + half) }
    }
}

/// Under one wind, over maps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindSummary {
    /// Exact success rate.
    pub success: Interval,
    /// Exact hole rate.
    pub hole: Interval,
    /// Exact mean risk.
    pub mean_risk: Interval,
}

/// One method (or spread) over the maps of one size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodSummary {
    /// Maps.
    pub maps: usize,
    /// Fraction of maps where the greedy wind-free path reached the goal.
    pub reached_goal: f64,
    /// Steps / shortest over the goal-reaching maps.
    pub steps_per_shortest: Interval,
    /// Risk per cell over the goal-reaching maps.
    pub risk_per_cell: Interval,
    /// EVD over all maps.
    pub evd: Interval,
    /// Normalised EVD over all maps.
    pub normalized_evd: Interval,
    /// EVD / (V* − V^{A*}) over the maps where A* is not already optimal.
    pub normalized_evd_astar: Interval,
    /// Per wind (the keys of the maps' `winds`).
    pub winds: BTreeMap<String, WindSummary>,
}

fn summarize_method(ms: &[&MethodReport]) -> MethodSummary {
    let reached: Vec<&&MethodReport> = ms.iter().filter(|m| m.reached_goal).collect();
    let mut winds = BTreeMap::new();
    if let Some(first) = ms.first() {
        for w in first.winds.keys() {
            let col = |f: fn(&super::WindReport) -> f64| -> Vec<f64> {
                ms.iter().filter_map(|m| m.winds.get(w).map(f)).collect()
            };
            winds.insert(
                w.clone(),
                WindSummary {
                    success: Interval::of(&col(|x| x.success)),
                    hole: Interval::of(&col(|x| x.hole)),
                    mean_risk: Interval::of(&col(|x| x.mean_risk)),
                },
            );
        }
    }
    MethodSummary {
        maps: ms.len(),
        reached_goal: if ms.is_empty() { 0.0 } else { reached.len() as f64 / ms.len() as f64 },
        steps_per_shortest: Interval::of(&reached.iter().map(|m| m.steps_per_shortest).collect::<Vec<_>>()),
        risk_per_cell: Interval::of(&reached.iter().map(|m| m.risk_per_cell).collect::<Vec<_>>()),
        evd: Interval::of(&ms.iter().filter_map(|m| m.evd).collect::<Vec<_>>()),
        normalized_evd: Interval::of(&ms.iter().filter_map(|m| m.normalized_evd).collect::<Vec<_>>()),
        normalized_evd_astar: Interval::of(
            &ms.iter().filter_map(|m| m.normalized_evd_astar).collect::<Vec<_>>(),
        ),
        winds,
    }
}

/// A paired comparison of risk per cell, over the maps where both reached the goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Paired {
    /// The difference `a − b` per map.
    pub difference: Interval,
    /// `mean(a) / mean(b)` over the same maps (`None` when `mean(b)` is 0 or no map counts).
    pub ratio: Option<f64>,
}

fn paired(a: &[Option<f64>], b: &[Option<f64>]) -> Paired {
    let pairs: Vec<(f64, f64)> = a.iter().zip(b).filter_map(|(x, y)| Some(((*x)?, (*y)?))).collect();
    let d: Vec<f64> = pairs.iter().map(|(x, y)| x - y).collect();
    let (sa, sb) = pairs.iter().fold((0.0, 0.0), |(p, q), (x, y)| (p + x, q + y));
    Paired { difference: Interval::of(&d), ratio: (sb > 0.0).then(|| sa / sb) }
}

/// The maps of one size (or all maps, `size = None`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeSummary {
    /// Map side, `None` for every map together.
    pub size: Option<usize>,
    /// Maps.
    pub maps: usize,
    /// Per method, and the spreads `astar_orders` (per map the mean over the 24 orders) and
    /// `shaped_q_seeds` (per map the mean over the seeds).
    pub methods: BTreeMap<String, MethodSummary>,
    /// Risk per cell, paired per map: `eirl − astar_orders`, `eirl − shaped_q_seeds`,
    /// `risk_neutral − shaped_q_seeds`, `eirl − oracle`.
    pub paired: BTreeMap<String, Paired>,
}

/// Risk per cell of a method on a map where it reached the goal.
fn rpc(m: Option<&MethodReport>) -> Option<f64> {
    m.filter(|m| m.reached_goal).map(|m| m.risk_per_cell)
}

/// Per map, the seed- or order-mean spread as a method report.
pub(super) fn spread_as_method(m: &MethodReport, spread: &super::Spread) -> MethodReport {
    MethodReport {
        reached_goal: spread.reached_goal > 0.0,
        steps: m.steps,
        steps_per_shortest: spread.steps_per_shortest_mean.unwrap_or(m.steps_per_shortest),
        risk: spread.mean.unwrap_or(f64::NAN),
        risk_per_cell: spread.risk_per_cell_mean.unwrap_or(f64::NAN),
        evd: spread.evd_mean,
        normalized_evd: spread.normalized_evd_mean,
        normalized_evd_astar: None,
        v_start: None,
        winds: spread.winds_mean.clone(),
        path: Vec::new(),
        orders: None,
        seeds: None,
    }
}

fn series(map: &MapReport) -> BTreeMap<String, MethodReport> {
    let mut out = map.methods.clone();
    if let Some(a) = map.methods.get("astar")
        && let Some(o) = &a.orders
    {
        out.insert("astar_orders".into(), spread_as_method(a, o));
    }
    if let Some(q) = map.methods.get("shaped_q")
        && let Some(s) = &q.seeds
    {
        out.insert("shaped_q_seeds".into(), spread_as_method(q, s));
    }
    out
}

fn summarize_size(size: Option<usize>, maps: &[&MapReport]) -> SizeSummary {
    let all: Vec<BTreeMap<String, MethodReport>> = maps.iter().map(|m| series(m)).collect();
    let mut names: Vec<String> = all.iter().flat_map(|m| m.keys().cloned()).collect();
    names.sort();
    names.dedup();
    let methods = names
        .iter()
        .map(|n| {
            let ms: Vec<&MethodReport> = all.iter().filter_map(|m| m.get(n)).collect();
            (n.clone(), summarize_method(&ms))
        })
        .collect();
    let col = |n: &str| -> Vec<Option<f64>> { all.iter().map(|m| rpc(m.get(n))).collect() };
    let mut paired_map = BTreeMap::new();
    for (a, b) in [
        ("eirl", "astar_orders"),
        ("eirl", "shaped_q_seeds"),
        ("risk_neutral", "shaped_q_seeds"),
        ("eirl", "oracle"),
    ] {
        paired_map.insert(format!("{a}-{b}"), paired(&col(a), &col(b)));
    }
    SizeSummary { size, maps: maps.len(), methods, paired: paired_map }
}

/// One target of the benchmark, checked on the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    /// Short name.
    pub name: String,
    /// The rule, in words.
    pub rule: String,
    /// The measured value (the worst over sizes where the rule says "at every size").
    pub value: Option<f64>,
    /// Whether it holds.
    pub met: bool,
}

/// Everything over maps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Per map side, ascending.
    pub sizes: Vec<SizeSummary>,
    /// Every map together.
    pub all: SizeSummary,
    /// The channel sweep's rewards over every map, by channel name.
    pub channels: BTreeMap<String, MethodSummary>,
    /// The targets.
    pub targets: Vec<Target>,
}

fn target(name: &str, rule: &str, value: Option<f64>, ok: impl Fn(f64) -> bool) -> Target {
    Target { name: name.into(), rule: rule.into(), value, met: value.is_some_and(ok) }
}

fn worst(values: impl Iterator<Item = Option<f64>>, max: bool) -> Option<f64> {
    let v: Vec<Option<f64>> = values.collect();
    if v.is_empty() || v.iter().any(Option::is_none) {
        return None;
    }
    let it = v.into_iter().flatten();
    Some(if max { it.fold(f64::NEG_INFINITY, f64::max) } else { it.fold(f64::INFINITY, f64::min) })
}

fn targets(maps: &[MapReport], sizes: &[SizeSummary], all: &SizeSummary) -> Vec<Target> {
    let get = |m: &MapReport, n: &str| m.methods.get(n).cloned();
    // Goal reached where A* reaches it (A* always does on a solvable map).
    let astar_ok: Vec<&MapReport> =
        maps.iter().filter(|m| get(m, "astar").is_some_and(|a| a.reached_goal)).collect();
    let eirl_ok = astar_ok.iter().filter(|m| get(m, "eirl").is_some_and(|e| e.reached_goal)).count();
    let reach = (!astar_ok.is_empty()).then(|| eirl_ok as f64 / astar_ok.len() as f64);
    let steps = all.methods.get("eirl").and_then(|m| m.steps_per_shortest.mean);
    let ratio = |key: &str| worst(sizes.iter().map(|s| s.paired.get(key).and_then(|p| p.ratio)), true);
    let nevd = all.methods.get("eirl").and_then(|m| m.normalized_evd.mean);
    // Wind: the share of maps where EIRL's exact success is at least shaped Q-learning's (mean
    // over its seeds) at every wind in (0, 0.3].
    let mut wind_maps = 0usize;
    let mut wind_ok = 0usize;
    for m in maps {
        let (Some(e), Some(q)) = (get(m, "eirl"), get(m, "shaped_q")) else { continue };
        let qs = q.seeds.as_ref().map_or(&q.winds, |s| &s.winds_mean);
        let windy: Vec<&String> =
            e.winds.keys().filter(|w| w.parse::<f64>().is_ok_and(|x| x > 0.0 && x <= 0.3)).collect();
        if windy.is_empty() {
            continue;
        }
        wind_maps += 1;
        if windy.iter().all(|w| match (e.winds.get(*w), qs.get(*w)) {
            (Some(a), Some(b)) => a.success >= b.success - 1e-12,
            _ => false,
        }) {
            wind_ok += 1;
        }
    }
    let wind = (wind_maps > 0).then(|| wind_ok as f64 / wind_maps as f64);
    let rn = worst(
        sizes.iter().map(|s| {
            s.paired.get("risk_neutral-shaped_q_seeds").and_then(|p| p.ratio).map(|r| (r - 1.0).abs())
        }),
        true,
    );
    vec![
        target(
            "reach",
            "EIRL reaches the goal (wind-free) on at least 99 % of the maps where A* does",
            reach,
            |v| v >= 0.99,
        ),
        target("steps", "EIRL's mean steps at most 1.05 × the shortest", steps, |v| v <= 1.05),
        target(
            "risk_vs_astar",
            "EIRL's mean risk per cell at most 0.55 × A*'s mean over the 24 orders, at every size",
            ratio("eirl-astar_orders"),
            |v| v <= 0.55,
        ),
        target(
            "risk_vs_shaped_q",
            "EIRL's mean risk per cell at most 0.6 × shaped Q-learning's (mean over seeds), at every size",
            ratio("eirl-shaped_q_seeds"),
            |v| v <= 0.6,
        ),
        target("normalized_evd", "EIRL's mean normalised EVD at most 0.1", nevd, |v| v <= 0.1),
        target(
            "wind",
            "EIRL's exact success at least shaped Q-learning's (mean over seeds) at every wind in (0, 0.3] on at least 90 % of maps",
            wind,
            |v| v >= 0.9,
        ),
        target(
            "risk_neutral_control",
            "check of the benchmark: the risk-neutral control's risk per cell within 20 % of shaped Q-learning's, at every size (shown: the largest |ratio − 1|)",
            rn,
            |v| v <= 0.2,
        ),
    ]
}

/// Summarises `maps` per size and overall, and checks the targets.
pub fn summarize(maps: &[MapReport]) -> Summary {
    let mut sizes: Vec<usize> = maps.iter().map(|m| m.size).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let per: Vec<SizeSummary> = sizes
        .iter()
        .map(|&n| summarize_size(Some(n), &maps.iter().filter(|m| m.size == n).collect::<Vec<_>>()))
        .collect();
    let all = summarize_size(None, &maps.iter().collect::<Vec<_>>());
    let targets = targets(maps, &per, &all);
    let mut names: Vec<&String> = maps.iter().flat_map(|m| m.channels.keys()).collect();
    names.sort();
    names.dedup();
    let channels = names
        .into_iter()
        .map(|n| {
            (n.clone(), summarize_method(&maps.iter().filter_map(|m| m.channels.get(n)).collect::<Vec<_>>()))
        })
        .collect();
    Summary { sizes: per, all, channels, targets }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_matches_the_t_table() {
        // n = 2, sd = √2/…: mean 1, t_{0.975,1} = 12.706.
        let i = Interval::of(&[0.0, 2.0]);
        assert_eq!(i.mean, Some(1.0));
        let half = i.hi.unwrap() - 1.0;
        assert!((half - 12.706_2 * (2.0f64 / 2.0).sqrt()).abs() < 1e-3, "{half}");
        assert_eq!(Interval::of(&[]).mean, None);
        assert_eq!(Interval::of(&[3.0]).lo, Some(3.0));
    }
}
