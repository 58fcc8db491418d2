//! ANSI rendering of a map, optionally with an agent and a path.

use crate::map::{GridMap, Tile};

/// What to draw over the map.
#[derive(Debug, Clone, Default)]
pub struct RenderOptions<'a> {
    /// The agent's cell, drawn highlighted (as Gymnasium's `ansi` mode does).
    pub agent: Option<usize>,
    /// Cells of a path, drawn as `*` over frozen cells.
    pub path: &'a [usize],
    /// Whether to emit ANSI colour codes; without them the output is plain text.
    pub color: bool,
}

const RESET: &str = "\x1b[0m";

impl GridMap {
    /// Renders the map as text, one line per row.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{GridMap, RenderOptions};
    /// let map = GridMap::builtin("4x4").unwrap();
    /// let text = map.render(&RenderOptions { path: &[0, 1, 2], ..Default::default() });
    /// assert_eq!(text.lines().next(), Some("S**F"));
    /// ```
    pub fn render(&self, opts: &RenderOptions<'_>) -> String {
        let mut on_path = vec![false; self.n_states()];
        for &s in opts.path {
            if s < on_path.len() {
                on_path[s] = true;
            }
        }
        let mut out = String::with_capacity(self.n_states() * if opts.color { 12 } else { 1 } + self.rows());
        for r in 0..self.rows() {
            for c in 0..self.cols() {
                let s = r * self.cols() + c;
                let t = self.tile(s);
                let ch = if on_path[s] && matches!(t, Tile::Frozen) { '*' } else { t.as_char() };
                if opts.color {
                    let style = if opts.agent == Some(s) {
                        "\x1b[41m"
                    } else if on_path[s] {
                        "\x1b[1;33m"
                    } else {
                        match t {
                            Tile::Hole => "\x1b[34m",
                            Tile::Goal => "\x1b[1;32m",
                            Tile::Start => "\x1b[1m",
                            Tile::Frozen => "",
                        }
                    };
                    out.push_str(style);
                    out.push(ch);
                    if !style.is_empty() {
                        out.push_str(RESET);
                    }
                } else if opts.agent == Some(s) {
                    out.push('A');
                } else {
                    out.push(ch);
                }
            }
            out.push('\n');
        }
        out
    }
}
