//! Shortest paths on a 2-D grid: A* and, for boolean uniform-cost grids, Jump Point Search.
//!
//! A grid is a row-major slice of cells, borrowed, never copied: either an occupancy grid (`true` =
//! blocked) or a Nav2-style `u8` costmap (0 free … 252, [`INSCRIBED`] 253, [`LETHAL`] 254, [`UNKNOWN`]
//! 255). Cells are `(row, col)`. Moves go to the 8 neighbours (4 with `diagonal = false`); a straight
//! step has length 1, a diagonal one √2, and a diagonal step needs both cells it passes between to be
//! free unless `corner_cutting` is on (the Moving AI benchmark rule). On a costmap, entering a cell of
//! cost `c` costs `length × (1 + k·c/252)` with `k` = [`PlanOptions::cost_multiplier`] (Nav2 Smac's
//! rule); cells of cost ≥ 253 are blocked, and unknown cells too unless `allow_unknown` (they then cost
//! as much as a cell of 252). Since every step costs at least its length, the octile distance
//! (Manhattan when 4-connected) is an admissible and consistent heuristic, so the first time the goal
//! leaves the open list its cost is optimal.
//!
//! Ties in the open list (equal f-costs) go to the node pushed last, the deeper one (larger g), and
//! the search depends only on its input, so it is deterministic.
//!
//! The search state lives in flat arrays indexed by cell (g-cost, parent, a closed bitset) that are
//! allocated zeroed, so the operating system maps only the pages a search touches; the open list is a
//! radix heap on the f-cost's bits with lazy deletion (a push is O(1), since A* with a consistent
//! heuristic pops f-costs in non-decreasing order); f-costs equal to ~10⁻¹² relative count as ties
//! (see [`key`]). A* keeps 8 bytes per cell (g with the flags and
//! the move that reached the cell in its lowest bits); on a 4-connected boolean grid, where g and f
//! are integers and f takes two values at a time, 4 bytes per cell and a two-stack bucket queue. On
//! an 8-connected boolean grid (canonical A*) 4 bytes per cell too, and a byte of each cell's free
//! neighbours, both kept by the thread for its next search, which zeroes only what the last one wrote.
//!
//! ```
//! use afdsc::astar::{plan, Grid, PlanOptions};
//!
//! // . . .
//! // # # .
//! // . . .
//! let blocked = [false, false, false, true, true, false, false, false, false];
//! let grid = Grid::occupancy(&blocked, 3, 3).unwrap();
//! // no corner cutting: the way round the wall's end keeps to free cells
//! let path = plan(&grid, (0, 0), (2, 0), &PlanOptions::default()).unwrap();
//! assert_eq!(path.cells, vec![(0, 0), (0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0)]);
//! assert_eq!(path.cost, 6.0);
//! // with corner cutting the path clips the wall's corners
//! let cut = PlanOptions { corner_cutting: true, ..PlanOptions::default() };
//! let path = plan(&grid, (0, 0), (2, 0), &cut).unwrap();
//! assert_eq!(path.cells, vec![(0, 0), (0, 1), (1, 2), (2, 1), (2, 0)]);
//! assert!((path.cost - (2.0 + 2.0 * std::f64::consts::SQRT_2)).abs() < 1e-12);
//! ```

mod bits;
mod canonical;
mod cells;
mod jps;
mod queues;
mod search;
#[cfg(test)]
mod tests;

use std::collections::VecDeque;
use std::f64::consts::SQRT_2;

use crate::error::ParameterError;
pub use crate::error::PlanError;

use cells::{for_each_neighbour, Cell, CellModel, CostModel, Occupancy};
use queues::BitSet;
use search::Search;
/// Highest costmap value that is still traversable (Nav2's `MAX_NON_OBSTACLE`).
pub const MAX_FREE: u8 = 252;
/// The robot's centre in this cell means a collision (Nav2's `INSCRIBED_INFLATED_OBSTACLE`).
pub const INSCRIBED: u8 = 253;
/// An obstacle (Nav2's `LETHAL_OBSTACLE`).
pub const LETHAL: u8 = 254;
/// Never observed (Nav2's `NO_INFORMATION`).
pub const UNKNOWN: u8 = 255;

/// Which search runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// A* over every neighbour.
    AStar,
    /// Jump Point Search (Harabor & Grastien 2011, in its no-corner-cutting form): the same optimal cost
    /// as A*, far fewer heap operations. Only for occupancy grids, 8-connected, without corner cutting.
    Jps,
}

impl Algorithm {
    /// `"astar"` or `"jps"`.
    pub fn from_name(name: &str) -> Result<Self, ParameterError> {
        match name {
            "astar" | "a*" => Ok(Self::AStar),
            "jps" => Ok(Self::Jps),
            other => Err(ParameterError::new(
                "algorithm",
                format!("expected \"astar\" or \"jps\", got {other:?}"),
            )),
        }
    }
}

/// Everything a search can be asked for besides the grid and its two ends.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// 8-connected when true, 4-connected when false.
    pub diagonal: bool,
    /// Allow a diagonal step between two blocked cells' corners (needs only the target cell free).
    pub corner_cutting: bool,
    pub algorithm: Algorithm,
    /// k in `length × (1 + k·cost/252)`; costmaps only. Nav2 Smac's default is 2.
    pub cost_multiplier: f64,
    /// Treat [`UNKNOWN`] cells of a costmap as traversable (at the cost of a 252 cell).
    pub allow_unknown: bool,
    /// Radius in cells: when the goal is blocked or unreachable, plan to the reachable free cell nearest
    /// to it (Euclidean, ties by row-major index) within this radius. 0 = the goal or nothing.
    pub goal_tolerance: f64,
    /// Give up with [`PlanError::ExpansionLimit`] after this many expansions.
    pub max_expansions: Option<usize>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            diagonal: true,
            corner_cutting: false,
            algorithm: Algorithm::AStar,
            cost_multiplier: 2.0,
            allow_unknown: false,
            goal_tolerance: 0.0,
            max_expansions: None,
        }
    }
}

impl PlanOptions {
    /// Checks the numbers and that the algorithm suits the connectivity.
    pub fn validate(&self) -> Result<(), ParameterError> {
        crate::error::require_non_negative("cost_multiplier", self.cost_multiplier)?;
        crate::error::require_non_negative("goal_tolerance", self.goal_tolerance)?;
        if self.algorithm == Algorithm::Jps && (!self.diagonal || self.corner_cutting) {
            return Err(ParameterError::new(
                "algorithm",
                "\"jps\" is implemented for 8-connected grids without corner cutting (diagonal=True, corner_cutting=False)",
            ));
        }
        Ok(())
    }
}

/// The cells of a grid, borrowed.
#[derive(Debug, Clone, Copy)]
pub enum Cells<'a> {
    /// `true` = blocked.
    Occupancy(&'a [bool]),
    /// Nav2 costmap values.
    Costmap(&'a [u8]),
}

/// A row-major grid of `rows × cols` cells, borrowed from the caller.
#[derive(Debug, Clone, Copy)]
pub struct Grid<'a> {
    cells: Cells<'a>,
    rows: usize,
    cols: usize,
}

impl<'a> Grid<'a> {
    /// An occupancy grid; `cells.len()` must be `rows × cols` (> 0, < 2³² cells).
    pub fn occupancy(cells: &'a [bool], rows: usize, cols: usize) -> Result<Self, ParameterError> {
        Self::new(Cells::Occupancy(cells), cells.len(), rows, cols)
    }

    /// A Nav2-style costmap; `cells.len()` must be `rows × cols` (> 0, < 2³² cells).
    pub fn costmap(cells: &'a [u8], rows: usize, cols: usize) -> Result<Self, ParameterError> {
        Self::new(Cells::Costmap(cells), cells.len(), rows, cols)
    }

    fn new(cells: Cells<'a>, len: usize, rows: usize, cols: usize) -> Result<Self, ParameterError> {
        if rows == 0 || cols == 0 {
            return Err(ParameterError::new(
                "grid",
                format!("must have at least one cell, got shape ({rows}, {cols})"),
            ));
        }
        if rows.checked_mul(cols) != Some(len) {
            return Err(ParameterError::new(
                "grid",
                format!("{len} cells do not fill a {rows}×{cols} grid"),
            ));
        }
        if len >= u32::MAX as usize {
            return Err(ParameterError::new(
                "grid",
                format!("{len} cells: at most 2^32 - 1 are supported"),
            ));
        }
        Ok(Self { cells, rows, cols })
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn cells(&self) -> Cells<'a> {
        self.cells
    }
}

/// A path found by [`plan`].
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// Every cell from the start to the reached goal, both included, each a king's move from the last.
    pub cells: Vec<(usize, usize)>,
    /// Sum of the step costs (the path length on an occupancy grid).
    pub cost: f64,
    /// Nodes taken from the open list and expanded (jump points for JPS), over every search run.
    pub expansions: usize,
    /// The goal reached: the requested one, or the cell chosen by the goal tolerance.
    pub goal: (usize, usize),
}

/// Finds a cheapest path from `start` to `goal`.
///
/// Contract: `start` must be inside the grid and free; so must `goal` unless `options.goal_tolerance`
/// finds a reachable free cell near it. The returned path starts at `start`, ends at `path.goal`, and
/// its cost is the minimum over all paths under the move rules of the module documentation.
/// `start == goal` gives a one-cell path of cost 0. Never panics on any input.
///
/// ```
/// use afdsc::astar::{plan, Grid, PlanError, PlanOptions};
///
/// // a wall splits the grid: no path, unless the goal tolerance lets us stop next to it
/// let blocked = [false, true, false, false, true, false];
/// let grid = Grid::occupancy(&blocked, 2, 3).unwrap();
/// assert!(matches!(plan(&grid, (0, 0), (0, 2), &PlanOptions::default()), Err(PlanError::NoPath { .. })));
/// let near = PlanOptions { goal_tolerance: 2.0, ..PlanOptions::default() };
/// assert_eq!(plan(&grid, (0, 0), (0, 2), &near).unwrap().goal, (0, 0));
/// ```
pub fn plan(
    grid: &Grid<'_>,
    start: (usize, usize),
    goal: (usize, usize),
    options: &PlanOptions,
) -> Result<Path, PlanError> {
    options.validate()?;
    match grid.cells {
        Cells::Occupancy(cells) => plan_with(&Occupancy(cells), grid, start, goal, options),
        Cells::Costmap(cells) => {
            if options.algorithm == Algorithm::Jps {
                return Err(
                    ParameterError::new("algorithm", "\"jps\" needs a boolean occupancy grid (uniform cost)").into(),
                );
            }
            plan_with(&CostModel::new(cells, options), grid, start, goal, options)
        }
    }
}

fn plan_with<M: CellModel>(
    model: &M,
    grid: &Grid<'_>,
    start: (usize, usize),
    goal: (usize, usize),
    options: &PlanOptions,
) -> Result<Path, PlanError> {
    let (rows, cols) = (grid.rows, grid.cols);
    for (which, (row, col)) in [("start", start), ("goal", goal)] {
        if row >= rows || col >= cols {
            return Err(PlanError::OutsideMap {
                which,
                row: row as i64,
                col: col as i64,
                rows,
                cols,
            });
        }
    }
    let start_index = start.0 * cols + start.1;
    let goal_index = goal.0 * cols + goal.1;
    if !model.passable(start_index) {
        return Err(PlanError::Blocked {
            which: "start",
            row: start.0,
            col: start.1,
            value: model.describe(start_index),
        });
    }
    let mut search = Search::new(rows, cols, options, M::UNIFORM);
    let mut expansions = 0;
    if model.passable(goal_index) {
        match search.run(model, start_index, goal_index, options) {
            Ok(path) => return Ok(search.finish(path, expansions)),
            Err(PlanError::NoPath { expansions: spent, .. }) if options.goal_tolerance > 0.0 => expansions += spent,
            Err(PlanError::NoPath { expansions: spent, .. }) => {
                return Err(PlanError::NoPath {
                    start,
                    goal,
                    expansions: spent,
                })
            }
            Err(error) => return Err(error),
        }
    } else if options.goal_tolerance == 0.0 {
        return Err(PlanError::Blocked {
            which: "goal",
            row: goal.0,
            col: goal.1,
            value: model.describe(goal_index),
        });
    }
    // Goal tolerance: the nearest free cell within the radius that the start can reach.
    let reachable = reachable_from(model, rows, cols, start_index, options);
    let radius = options.goal_tolerance;
    let reach = radius.floor() as usize;
    let mut best: Option<(f64, usize)> = None;
    for row in goal.0.saturating_sub(reach)..(goal.0 + reach + 1).min(rows) {
        for col in goal.1.saturating_sub(reach)..(goal.1 + reach + 1).min(cols) {
            let (dr, dc) = (row as f64 - goal.0 as f64, col as f64 - goal.1 as f64);
            let distance = (dr * dr + dc * dc).sqrt();
            let index = row * cols + col;
            if distance <= radius && reachable.get(index) && best.is_none_or(|(d, _)| distance < d) {
                best = Some((distance, index));
            }
        }
    }
    let Some((_, target)) = best else {
        return Err(PlanError::NoPath {
            start,
            goal,
            expansions,
        });
    };
    let mut search = Search::new(rows, cols, options, M::UNIFORM);
    let path = search.run(model, start_index, target, options)?;
    Ok(search.finish(path, expansions))
}

/// Every cell the start reaches under the move rules (breadth-first), for the goal tolerance.
fn reachable_from<M: CellModel>(model: &M, rows: usize, cols: usize, start: usize, options: &PlanOptions) -> BitSet {
    let mut seen = BitSet::new(rows * cols);
    let mut queue = VecDeque::from([start]);
    seen.set(start);
    let mut neighbours = Vec::with_capacity(8);
    while let Some(index) = queue.pop_front() {
        neighbours.clear();
        for_each_neighbour(
            model,
            (rows, cols),
            Cell::at(index, cols),
            options,
            |next, _, _, _, _| neighbours.push(next),
        );
        for &next in &neighbours {
            if !seen.get(next) {
                seen.set(next);
                queue.push_back(next);
            }
        }
    }
    seen
}

/// Octile distance (Manhattan when `diagonal` is false) between cells `dr` rows and `dc` columns apart.
#[inline(always)]
pub fn octile(dr: usize, dc: usize, diagonal: bool) -> f64 {
    // through u32 (exact: grids have fewer than 2³² cells): one instruction on x86-64, where a 64-bit
    // unsigned conversion takes several, on the chain of dependent float operations of every push
    let (dr, dc) = (dr as u32 as f64, dc as u32 as f64);
    if diagonal {
        dr + dc + (SQRT_2 - 2.0) * dr.min(dc)
    } else {
        dr + dc
    }
}
