//! Maps: rows of `S F H G`, the built-in Gymnasium maps and seeded random maps.

use crate::error::{Error, Result};
use crate::limits;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One cell of a map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Tile {
    /// `S`: the start cell (frozen for the dynamics and the reward).
    Start,
    /// `F`: frozen, safe.
    Frozen,
    /// `H`: a hole; entering it ends the episode as a fall.
    Hole,
    /// `G`: a goal; entering it ends the episode as a success.
    Goal,
}

impl Tile {
    /// The map character of this tile.
    pub fn as_char(self) -> char {
        match self {
            Tile::Start => 'S',
            Tile::Frozen => 'F',
            Tile::Hole => 'H',
            Tile::Goal => 'G',
        }
    }

    /// Whether entering this tile ends the episode (`H` or `G`).
    pub fn is_terminal(self) -> bool {
        matches!(self, Tile::Hole | Tile::Goal)
    }
}

/// The four moves, in Gymnasium's order and numbering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Action {
    /// 0: one column left.
    Left = 0,
    /// 1: one row down.
    Down = 1,
    /// 2: one column right.
    Right = 2,
    /// 3: one row up.
    Up = 3,
}

impl Action {
    /// All four actions in index order.
    pub const ALL: [Action; 4] = [Action::Left, Action::Down, Action::Right, Action::Up];

    /// The action with index `i` (`0..4`).
    ///
    /// # Errors
    /// [`Error::InvalidAction`] outside `0..4`.
    pub fn from_index(i: i64) -> Result<Self> {
        match i {
            0 => Ok(Action::Left),
            1 => Ok(Action::Down),
            2 => Ok(Action::Right),
            3 => Ok(Action::Up),
            _ => Err(Error::InvalidAction(i)),
        }
    }

    /// The action's letter: `L D R U`.
    pub fn letter(self) -> char {
        ['L', 'D', 'R', 'U'][self as usize]
    }

    /// The action for a letter `L D R U` (either case).
    pub fn from_letter(c: char) -> Option<Self> {
        match c.to_ascii_uppercase() {
            'L' => Some(Action::Left),
            'D' => Some(Action::Down),
            'R' => Some(Action::Right),
            'U' => Some(Action::Up),
            _ => None,
        }
    }
}

/// The built-in maps, equal to Gymnasium's `MAPS`.
pub const BUILTIN_MAPS: [(&str, &[&str]); 2] = [
    ("4x4", &["SFFF", "FHFH", "FFFH", "HFFG"]),
    (
        "8x8",
        &["SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF", "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"],
    ),
];

/// A rectangular map of tiles with exactly one start and at least one goal.
///
/// State `s = row * cols + col`, as in Gymnasium.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, Tile};
/// let map = GridMap::builtin("4x4").unwrap();
/// assert_eq!((map.rows(), map.cols()), (4, 4));
/// assert_eq!(map.tile(5), Tile::Hole);
/// assert!(GridMap::from_rows(&["SFX", "FFG"]).is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GridMap {
    rows: usize,
    cols: usize,
    tiles: Vec<Tile>,
    start: usize,
    goals: Vec<usize>,
}

impl GridMap {
    /// Parses rows of `S F H G`.
    ///
    /// # Errors
    /// [`Error::EmptyMap`], [`Error::RaggedRow`], [`Error::UnknownTile`] (with row, column and
    /// character), [`Error::StartCount`] or [`Error::NoGoal`]; [`Error::SizeLimit`] for more than
    /// [`limits::MAX_CELLS`] cells.
    pub fn from_rows<S: AsRef<str>>(rows: &[S]) -> Result<Self> {
        let first = rows.first().ok_or(Error::EmptyMap)?.as_ref().chars().count();
        if first == 0 {
            return Err(Error::EmptyMap);
        }
        let cells = limits::checked_product("a map", rows.len(), first, limits::MAX_CELLS)?;
        let mut tiles = limits::try_vec("the map's cells", cells)?;
        for (r, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            let len = row.chars().count();
            if len != first {
                return Err(Error::RaggedRow { row: r, len, expected: first });
            }
            for (c, ch) in row.chars().enumerate() {
                tiles.push(match ch {
                    'S' => Tile::Start,
                    'F' => Tile::Frozen,
                    'H' => Tile::Hole,
                    'G' => Tile::Goal,
                    _ => return Err(Error::UnknownTile { row: r, col: c, ch }),
                });
            }
        }
        Self::from_tiles(rows.len(), first, tiles)
    }

    /// Parses a map from text: one row per line; blank lines and lines starting with `#` are
    /// skipped, surrounding whitespace trimmed.
    ///
    /// # Errors
    /// As [`GridMap::from_rows`].
    pub fn parse(text: &str) -> Result<Self> {
        let rows: Vec<&str> =
            text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).collect();
        Self::from_rows(&rows)
    }

    /// Builds a map from a tile vector in row-major order.
    ///
    /// # Errors
    /// [`Error::EmptyMap`] when `rows * cols == 0` or the vector has another length,
    /// [`Error::StartCount`], [`Error::NoGoal`].
    pub fn from_tiles(rows: usize, cols: usize, tiles: Vec<Tile>) -> Result<Self> {
        if rows == 0 || cols == 0 || rows.checked_mul(cols) != Some(tiles.len()) {
            return Err(Error::EmptyMap);
        }
        limits::check_size("a map", tiles.len() as u128, limits::MAX_CELLS)?;
        let starts: Vec<usize> = (0..tiles.len()).filter(|&s| tiles[s] == Tile::Start).collect();
        if starts.len() != 1 {
            return Err(Error::StartCount { count: starts.len() });
        }
        let goals: Vec<usize> = (0..tiles.len()).filter(|&s| tiles[s] == Tile::Goal).collect();
        if goals.is_empty() {
            return Err(Error::NoGoal);
        }
        Ok(Self { rows, cols, tiles, start: starts[0], goals })
    }

    /// A built-in map: `"4x4"` or `"8x8"` (Gymnasium's `MAPS`).
    ///
    /// # Errors
    /// [`Error::UnknownMap`] for any other name.
    pub fn builtin(name: &str) -> Result<Self> {
        BUILTIN_MAPS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, rows)| Self::from_rows(rows))
            .unwrap_or_else(|| Err(Error::UnknownMap(name.to_owned())))
    }

    /// A seeded random `size`×`size` map with Gymnasium's `generate_random_map` semantics: each
    /// cell frozen with probability `p`, else a hole; `S` top-left, `G` bottom-right; redrawn until
    /// `G` is reachable from `S`. The draws use ChaCha8 seeded with `seed`, so the same seed gives
    /// the same map on every platform (not the same map as Gymnasium's numpy generator).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `size < 2` or `p` outside `(0, 1]`; [`Error::SizeLimit`]
    /// when `size × size` is over [`limits::MAX_CELLS`]; [`Error::Unsolvable`] when no solvable
    /// map was drawn in 1000 tries (a `p` far below the percolation threshold).
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::GridMap;
    /// let a = GridMap::random(32, 0.8, 7).unwrap();
    /// assert_eq!(a, GridMap::random(32, 0.8, 7).unwrap());
    /// assert!(a.is_solvable());
    /// ```
    pub fn random(size: usize, p: f64, seed: u64) -> Result<Self> {
        if size < 2 {
            return Err(Error::InvalidParameter {
                name: "size",
                value: size.to_string(),
                why: "a random map needs a side of at least 2",
            });
        }
        if !(p > 0.0 && p <= 1.0) {
            return Err(Error::InvalidParameter {
                name: "p",
                value: p.to_string(),
                why: "the frozen probability must lie in (0, 1]",
            });
        }
        const TRIES: usize = 1000;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = limits::checked_product("a random map", size, size, limits::MAX_CELLS)?;
        let mut tiles = limits::try_filled("the map's cells", n, Tile::Frozen)?;
        for _ in 0..TRIES {
            limits::check_interrupt()?;
            for t in tiles.iter_mut() {
                *t = if rng.random::<f64>() < p { Tile::Frozen } else { Tile::Hole };
            }
            tiles[0] = Tile::Start;
            tiles[n - 1] = Tile::Goal;
            let map = Self { rows: size, cols: size, tiles: tiles.clone(), start: 0, goals: vec![n - 1] };
            if map.is_solvable() {
                return Ok(map);
            }
        }
        Err(Error::Unsolvable { size, p, tries: TRIES })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of states, `rows * cols`.
    pub fn n_states(&self) -> usize {
        self.tiles.len()
    }

    /// The tiles in row-major order.
    pub fn tiles(&self) -> &[Tile] {
        &self.tiles
    }

    /// The tile of state `s`. Panics if `s >= n_states()`.
    pub fn tile(&self, s: usize) -> Tile {
        self.tiles[s]
    }

    /// The start state.
    pub fn start(&self) -> usize {
        self.start
    }

    /// The goal states, ascending.
    pub fn goals(&self) -> &[usize] {
        &self.goals
    }

    /// `(row, col)` of state `s`.
    pub fn coords(&self, s: usize) -> (usize, usize) {
        (s / self.cols, s % self.cols)
    }

    /// Whether state `s` is a hole or a goal.
    pub fn is_terminal(&self, s: usize) -> bool {
        self.tiles[s].is_terminal()
    }

    /// The cell reached from `s` by one move in direction `a`; a move into the border stays put.
    #[inline]
    pub fn neighbor(&self, s: usize, a: Action) -> usize {
        self.step_from(s, s / self.cols, s % self.cols, a)
    }

    /// The four cells [`GridMap::neighbor`] reaches from `s`, in action order (one division).
    #[inline]
    pub fn neighbors(&self, s: usize) -> [usize; 4] {
        let (r, c) = (s / self.cols, s % self.cols);
        Action::ALL.map(|a| self.step_from(s, r, c, a))
    }

    /// The move rule: from `s` at `(r, c)` one cell in direction `a`, staying put at the border.
    #[inline]
    fn step_from(&self, s: usize, r: usize, c: usize, a: Action) -> usize {
        match a {
            Action::Left if c > 0 => s - 1,
            Action::Down if r + 1 < self.rows => s + self.cols,
            Action::Right if c + 1 < self.cols => s + 1,
            Action::Up if r > 0 => s - self.cols,
            _ => s,
        }
    }

    /// Whether a goal is reachable from the start through non-hole cells (4 moves).
    pub fn is_solvable(&self) -> bool {
        let mut seen = vec![false; self.n_states()];
        let mut stack = vec![self.start];
        seen[self.start] = true;
        while let Some(s) = stack.pop() {
            if self.tiles[s] == Tile::Goal {
                return true;
            }
            for a in Action::ALL {
                let t = self.neighbor(s, a);
                if !seen[t] && self.tiles[t] != Tile::Hole {
                    seen[t] = true;
                    stack.push(t);
                }
            }
        }
        false
    }

    /// The map as rows of `S F H G`.
    pub fn to_rows(&self) -> Vec<String> {
        self.tiles.chunks(self.cols).map(|row| row.iter().map(|t| t.as_char()).collect()).collect()
    }
}

impl std::fmt::Display for GridMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for row in self.to_rows() {
            writeln!(f, "{row}")?;
        }
        Ok(())
    }
}

impl GridMap {
    /// The map a command line names: a file of `S F H G` rows when `spec` names an existing file
    /// (blank lines and `#` comments skipped, as [`GridMap::parse`]), else a built-in name or
    /// `random:SIZE:P:SEED` (the [`std::str::FromStr`] forms). A `spec` that looks like a path
    /// (it holds `/` or `\\`, or ends in `.txt` or `.map`) but names no file is an error, not a
    /// specification.
    ///
    /// # Errors
    /// [`Error::MapFile`] for a missing or unreadable file (not text, say); the map's own errors
    /// for bad content or a bad specification.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::GridMap;
    /// assert_eq!(GridMap::load("4x4").unwrap(), GridMap::builtin("4x4").unwrap());
    /// assert!(GridMap::load("maps/none.txt").unwrap_err().to_string().contains("does not exist"));
    /// ```
    pub fn load(spec: &str) -> Result<Self> {
        let spec = spec.trim();
        let path = std::path::Path::new(spec);
        let file_error = |why: String| Error::MapFile { path: spec.to_owned(), why };
        if path.is_file() {
            let bytes = std::fs::read(path).map_err(|e| file_error(format!("cannot be read: {e}")))?;
            let text = String::from_utf8(bytes).map_err(|e| file_error(format!("is not text: {e}")))?;
            return Self::parse(&text);
        }
        if spec.contains(['/', '\\']) || spec.ends_with(".txt") || spec.ends_with(".map") {
            return Err(file_error("does not exist".into()));
        }
        spec.parse()
    }
}

impl std::str::FromStr for GridMap {
    type Err = Error;

    /// A built-in name (`4x4`, `8x8`), `random:SIZE:P:SEED`, or rows separated by newlines or `/`.
    fn from_str(spec: &str) -> Result<Self> {
        if let Some(rest) = spec.strip_prefix("random:") {
            let bad = |why: &str| Error::BadMapSpec { spec: spec.to_owned(), why: why.to_owned() };
            let parts: Vec<&str> = rest.split(':').collect();
            if parts.len() != 3 {
                return Err(bad("expected random:SIZE:P:SEED, e.g. random:16:0.8:0"));
            }
            let size = parts[0].parse().map_err(|_| bad("SIZE must be a whole number"))?;
            let p = parts[1].parse().map_err(|_| bad("P must be a number in (0, 1]"))?;
            let seed = parts[2].parse().map_err(|_| bad("SEED must be a whole number"))?;
            return Self::random(size, p, seed);
        }
        if BUILTIN_MAPS.iter().any(|(n, _)| *n == spec) {
            return Self::builtin(spec);
        }
        if spec.contains('/') {
            let rows: Vec<&str> = spec.split('/').collect();
            return Self::from_rows(&rows);
        }
        Self::parse(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_problem() {
        assert_eq!(GridMap::from_rows(&["SFF", "FXG"]), Err(Error::UnknownTile { row: 1, col: 1, ch: 'X' }));
        assert_eq!(GridMap::from_rows(&["SFF", "FG"]), Err(Error::RaggedRow { row: 1, len: 2, expected: 3 }));
        assert_eq!(GridMap::from_rows(&["SFS", "FFG"]), Err(Error::StartCount { count: 2 }));
        assert_eq!(GridMap::from_rows(&["FFF", "FFG"]), Err(Error::StartCount { count: 0 }));
        assert_eq!(GridMap::from_rows(&["SFF", "FFF"]), Err(Error::NoGoal));
        assert_eq!(GridMap::from_rows::<&str>(&[]), Err(Error::EmptyMap));
        assert_eq!(GridMap::from_rows(&[""]), Err(Error::EmptyMap));
        assert!(matches!(GridMap::builtin("9x9"), Err(Error::UnknownMap(_))));
        assert!(matches!(GridMap::random(8, 0.0, 0), Err(Error::InvalidParameter { .. })));
        assert!(matches!(GridMap::random(8, 0.05, 0), Err(Error::Unsolvable { .. })));
        assert!(matches!("random:8:x:0".parse::<GridMap>(), Err(Error::BadMapSpec { .. })));
    }

    #[test]
    fn specs_parse() {
        let m: GridMap = "SF/HG".parse().unwrap();
        assert_eq!(m.to_rows(), vec!["SF", "HG"]);
        let r: GridMap = "random:16:0.8:3".parse().unwrap();
        assert_eq!(r, GridMap::random(16, 0.8, 3).unwrap());
        assert_eq!("8x8".parse::<GridMap>().unwrap(), GridMap::builtin("8x8").unwrap());
        assert_eq!(GridMap::parse("# comment\n SF \nHG\n").unwrap().to_rows(), vec!["SF", "HG"]);
    }

    #[test]
    fn neighbours_clip_at_the_border() {
        let m = GridMap::builtin("4x4").unwrap();
        assert_eq!(m.neighbor(0, Action::Left), 0);
        assert_eq!(m.neighbor(0, Action::Up), 0);
        assert_eq!(m.neighbor(0, Action::Right), 1);
        assert_eq!(m.neighbor(0, Action::Down), 4);
        assert_eq!(m.neighbor(15, Action::Right), 15);
        assert_eq!(m.neighbor(15, Action::Down), 15);
    }
}
