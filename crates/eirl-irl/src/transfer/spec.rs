//! Map specifications of the transfer benchmark: `random:N:p:SEED`, `random:N:p:A-B`, a built-in
//! name, or a file of `S F H G` rows.

use crate::error::{Error, Result};
use eirl_gridworld::GridMap;
use std::path::Path;

/// The largest target map side the benchmark accepts (1024 × 1024 cells: a few hundred MiB of
/// models and solver state at most, see ARCHITECTURE.md's size policy).
pub const MAX_SIDE: usize = 1024;
/// The most maps one specification may expand to.
pub const MAX_MAPS: usize = 100_000;

fn bad(spec: &str, why: String) -> Error {
    Error::BadSpec { spec: spec.to_owned(), why }
}

/// Splits `random:N:p:REST` into its fields, checking `N` and `p` (`None` when `spec` is not a
/// random spec).
fn random_fields(spec: &str) -> Result<Option<(usize, f64, &str)>> {
    let Some(rest) = spec.strip_prefix("random:") else { return Ok(None) };
    let parts: Vec<&str> = rest.split(':').collect();
    if parts.len() != 3 {
        return Err(bad(spec, "write random:SIZE:P:SEED or random:SIZE:P:FIRST-LAST".into()));
    }
    let n: usize =
        parts[0].parse().map_err(|_| bad(spec, format!("size {:?} is not a whole number", parts[0])))?;
    if !(2..=MAX_SIDE).contains(&n) {
        return Err(bad(
            spec,
            format!("size {n} is outside 2..={MAX_SIDE} (the largest map the benchmark accepts)"),
        ));
    }
    let p: f64 =
        parts[1].parse().map_err(|_| bad(spec, format!("frozen fraction {:?} is not a number", parts[1])))?;
    if !(p > 0.0 && p <= 1.0) {
        return Err(bad(spec, format!("frozen fraction {p} is outside (0, 1]")));
    }
    Ok(Some((n, p, parts[2])))
}

/// Expands one specification into single-map specifications: `random:N:p:A-B` gives
/// `random:N:p:A` … `random:N:p:B`; any other specification is checked and kept.
///
/// # Errors
/// [`Error::BadSpec`] naming the problem: a malformed spec, a size beyond [`MAX_SIDE`], an
/// inverted seed range (`A > B`), or more than [`MAX_MAPS`] maps.
///
/// # Examples
/// ```
/// use eirl_irl::expand_map_spec;
/// assert_eq!(expand_map_spec("random:16:0.8:3-5").unwrap().len(), 3);
/// assert!(expand_map_spec("random:16:0.8:5-3").is_err());
/// assert_eq!(expand_map_spec("8x8").unwrap(), vec!["8x8".to_string()]);
/// ```
pub fn expand_map_spec(spec: &str) -> Result<Vec<String>> {
    let spec = spec.trim();
    let Some((n, p, seeds)) = random_fields(spec)? else {
        if spec.is_empty() {
            return Err(bad(spec, "empty map specification".into()));
        }
        return Ok(vec![spec.to_owned()]);
    };
    let seed = |s: &str| -> Result<u64> {
        s.trim().parse().map_err(|_| bad(spec, format!("seed {s:?} is not a non-negative whole number")))
    };
    let (a, b) = match seeds.split_once('-') {
        Some((a, b)) => (seed(a)?, seed(b)?),
        None => {
            let s = seed(seeds)?;
            (s, s)
        }
    };
    if a > b {
        return Err(bad(spec, format!("seed range {a}-{b} is inverted (write the smaller seed first)")));
    }
    // In 128 bits: the range 0-18446744073709551615 holds 2⁶⁴ seeds, one more than a u64 counts
    // (the count wrapped to 0, passed the limit, and the expansion panicked "capacity overflow").
    let count = u128::from(b - a) + 1;
    if count > MAX_MAPS as u128 {
        return Err(bad(
            spec,
            format!("{count} maps in one range (at most {MAX_MAPS}: give a shorter seed range)"),
        ));
    }
    Ok((a..=b).map(|s| format!("random:{n}:{p}:{s}")).collect())
}

/// Loads the map of a single-map specification ([`GridMap::load`]: a file of `S F H G` rows when
/// `spec` names an existing file, else a built-in name or `random:N:p:SEED`), refusing a seed
/// range.
///
/// # Errors
/// [`Error::BadSpec`] for a random spec beyond [`MAX_SIDE`], a seed range or a missing map file;
/// the map's own errors for an unreadable file or bad content.
pub fn load_map_spec(spec: &str) -> Result<GridMap> {
    let spec = spec.trim();
    if !Path::new(spec).is_file() {
        if spec.contains('/') || spec.contains('\\') || spec.ends_with(".txt") || spec.ends_with(".map") {
            return Err(bad(spec, "no such map file".into()));
        }
        if random_fields(spec)?.is_some() && expand_map_spec(spec)?.len() != 1 {
            return Err(bad(spec, "a seed range names several maps; expand it first".into()));
        }
    }
    Ok(GridMap::load(spec)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_errors() {
        assert_eq!(
            expand_map_spec("random:8:0.8:0-2").unwrap(),
            ["random:8:0.8:0", "random:8:0.8:1", "random:8:0.8:2"]
        );
        for bad in
            ["random:8:0.8", "random:x:0.8:1", "random:8:1.5:1", "random:99999:0.8:1", "random:8:0.8:-1", ""]
        {
            assert!(expand_map_spec(bad).is_err(), "{bad}");
        }
        // The whole u64 range: 2⁶⁴ maps, refused by count (it wrapped to 0 and panicked).
        let e = expand_map_spec("random:8:0.8:0-18446744073709551615").unwrap_err().to_string();
        assert!(e.contains("18446744073709551616 maps"), "{e}");
        assert!(expand_map_spec("random:8:0.8:18446744073709551615").unwrap().len() == 1);
        let e = expand_map_spec("random:8:0.8:9-2").unwrap_err().to_string();
        assert!(e.contains("inverted"), "{e}");
        assert!(load_map_spec("random:8:0.8:1-3").is_err());
        assert!(load_map_spec("no/such/map.txt").unwrap_err().to_string().contains("no such map file"));
        assert_eq!(load_map_spec("random:8:0.8:4").unwrap().n_states(), 64);
    }
}
