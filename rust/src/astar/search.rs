//! A*: the search state in flat per-cell arrays, the open list, relaxation and path reconstruction; the
//! 4-connected uniform-grid variant with integer costs and a bucket queue.

use super::canonical::Canonical;
use super::cells::{direction_delta, for_each_neighbour, Cell, CellModel};
use super::queues::{key, PagedSlots, RadixHeap};
use super::{octile, Algorithm, Path, PlanError, PlanOptions};

/// A* keeps one 8-byte slot per cell: the g-cost's f64 bits with the 5 lowest mantissa bits replaced
/// by [`REACHED`], [`CLOSED`] and the direction of the move that reached the cell (3 bits), so the
/// state of a search is half the size of a (g, parent index) pair and a relaxation touches one word.
/// Dropping the 5 bits rounds each stored g down by < 2⁻⁴⁷ relative, which can only matter between
/// paths whose costs agree to ~14 digits; the cost reported is summed again along the path, exactly as
/// an untruncated search would have accumulated it.
pub(super) const REACHED: u64 = 1 << 4;
/// A* on a 4-connected uniform grid keeps one byte per cell: g modulo 16 in the top 4 bits, then
/// [`REACHED4`], [`CLOSED4`] and the move (2 bits). g itself is never needed: a successor's f is the
/// popped node's f plus 1 plus the change of the heuristic (±1), and g modulo 16 decides whether a cell
/// was reached more cheaply, because an open cell's stored g and a new one differ by at most 4 (both
/// were pushed with f between the minimum at the time and 2 more, and the cell is expanded once the
/// minimum passes its f). A quarter of a 4-byte state's memory, which bounds these searches on mazes.
pub(super) const REACHED4: u8 = 1 << 3;
pub(super) const CLOSED4: u8 = 1 << 2;
pub(super) const CLOSED: u64 = 1 << 3;
pub(super) const FLAGS: u64 = 0b11111;

pub(super) struct Search {
    pub(super) rows: usize,
    pub(super) cols: usize,
    /// JPS: one 16-byte slot per cell (in pages allocated as it reaches them), so a relaxation touches one
    /// cache line: `[g-cost bits, (closed << 32) | (1 + predecessor index)]`; all zero = never reached (the
    /// start is its own predecessor).
    pub(super) nodes: PagedSlots,
    /// A*'s state instead of `nodes`: see [`REACHED`].
    pub(super) slots: Vec<u64>,
    /// A* on a 4-connected uniform grid instead: see [`REACHED4`].
    pub(super) slots4: Vec<u8>,
    /// Canonical A* on an 8-connected uniform grid instead, its state kept apart: see `canonical::A_SHIFT`.
    pub(super) canonical: bool,
    pub(super) open: RadixHeap,
    pub(super) expansions: usize,
    pub(super) goal: (usize, f64),
    pub(super) diagonal: bool,
}

impl Search {
    pub(super) fn new(rows: usize, cols: usize, options: &PlanOptions, uniform: bool) -> Self {
        let len = rows * cols;
        let grid4 = options.algorithm == Algorithm::AStar && uniform && !options.diagonal;
        // (f stays below 2²⁴ there, so its fixed point, 2³² to a step, fits the step queue's u64 keys: g is
        // bounded by the move counts and h by the grid's size)
        let canonical = options.algorithm == Algorithm::AStar
            && uniform
            && options.diagonal
            && !options.corner_cutting
            && rows + cols < 1 << 22
            && super::canonical::padded_len(rows, cols) < u32::MAX as usize;
        Self {
            rows,
            cols,
            nodes: PagedSlots::new(if options.algorithm == Algorithm::Jps { len } else { 0 }),
            slots: if options.algorithm == Algorithm::AStar && !grid4 && !canonical {
                vec![0; len]
            } else {
                Vec::new()
            },
            slots4: if grid4 { vec![0; len] } else { Vec::new() },
            canonical,
            open: RadixHeap::new(),
            expansions: 0,
            goal: (0, 0.0),
            diagonal: options.diagonal,
        }
    }

    #[inline(always)]
    pub(super) fn heuristic(&self, row: usize, col: usize, goal_row: usize, goal_col: usize) -> f64 {
        octile(row.abs_diff(goal_row), col.abs_diff(goal_col), self.diagonal)
    }

    /// Runs the search; on success returns the cells (as indices) from start to goal.
    pub(super) fn run<M: CellModel>(
        &mut self,
        model: &M,
        start: usize,
        goal: usize,
        options: &PlanOptions,
    ) -> Result<Vec<usize>, PlanError> {
        if self.canonical {
            match self.astar_canonical(model, start, goal, options)? {
                Canonical::Path(cells, cost) => {
                    self.goal = (goal, cost);
                    return Ok(cells);
                }
                Canonical::NoPath => return Err(self.no_path(start, goal)),
                Canonical::Overflow => {
                    // a path longer than the 4-byte state holds: the 8-byte A* from scratch
                    self.canonical = false;
                    self.slots = vec![0; self.rows * self.cols];
                    self.open = RadixHeap::new();
                }
            }
        }
        let found = match options.algorithm {
            Algorithm::AStar if !self.slots4.is_empty() => self.astar_grid4(model, start, goal, options),
            Algorithm::AStar => self.astar(model, start, goal, options),
            Algorithm::Jps => self.jps(model, start, goal, options),
        }?;
        if !found {
            return Err(self.no_path(start, goal));
        }
        if !self.slots4.is_empty() {
            let (cells, cost) = self.astar_path(model, start, goal, |index| self.slots4[index] as u64 & 0b11);
            self.goal = (goal, cost);
            return Ok(cells);
        }
        if options.algorithm == Algorithm::AStar {
            let (cells, cost) = self.astar_path(model, start, goal, |index| self.slots[index] & 0b111);
            self.goal = (goal, cost);
            return Ok(cells);
        }
        self.goal = (goal, self.g(goal));
        let mut corners = vec![goal];
        let mut index = goal;
        while index != start {
            index = self.parent(index);
            corners.push(index);
        }
        corners.reverse();
        Ok(self.fill_segments(&corners))
    }

    fn no_path(&self, start: usize, goal: usize) -> PlanError {
        let cols = self.cols;
        PlanError::NoPath {
            start: (start / cols, start % cols),
            goal: (goal / cols, goal % cols),
            expansions: self.expansions,
        }
    }

    pub(super) fn finish(&self, indices: Vec<usize>, earlier_expansions: usize) -> Path {
        let cols = self.cols;
        let goal = self.goal.0;
        Path {
            cells: indices.iter().map(|&i| (i / cols, i % cols)).collect(),
            cost: self.goal.1,
            expansions: earlier_expansions + self.expansions,
            goal: (goal / cols, goal % cols),
        }
    }

    pub(super) fn start(&mut self, start: usize, goal_row: usize, goal_col: usize) {
        self.nodes[start] = [0.0f64.to_bits(), start as u64 + 1];
        let h = self.heuristic(start / self.cols, start % self.cols, goal_row, goal_col);
        self.open.push(key(h), start as u32);
    }

    /// Pops the next node to expand, skipping stale entries; `Err` when the expansion budget is spent.
    #[inline(always)]
    pub(super) fn pop(&mut self, options: &PlanOptions) -> Result<Option<usize>, PlanError> {
        while let Some((_, index)) = self.open.pop() {
            let index = index as usize;
            if self.nodes[index][1] >> 32 != 0 {
                continue;
            }
            if let Some(limit) = options.max_expansions {
                if self.expansions >= limit {
                    return Err(PlanError::ExpansionLimit { limit });
                }
            }
            self.nodes[index][1] |= 1 << 32;
            return Ok(Some(index));
        }
        Ok(None)
    }

    #[inline(always)]
    pub(super) fn g(&self, index: usize) -> f64 {
        f64::from_bits(self.nodes[index][0])
    }

    #[inline(always)]
    pub(super) fn parent(&self, index: usize) -> usize {
        (self.nodes[index][1] as u32) as usize - 1
    }

    /// Offers cell `to` the path through `from`, whose g-cost is `from_g`, towards the goal at (row, col).
    #[inline(always)]
    pub(super) fn relax(&mut self, from: usize, from_g: f64, to: Cell, step: f64, goal: (usize, usize)) {
        let Cell {
            index: to,
            row: to_row,
            col: to_col,
        } = to;
        let (goal_row, goal_col) = goal;
        let slot = self.nodes[to];
        if slot[1] >> 32 != 0 {
            return;
        }
        let g = from_g + step;
        if slot[1] == 0 || g < f64::from_bits(slot[0]) {
            self.nodes[to] = [g.to_bits(), from as u64 + 1];
            let h = self.heuristic(to_row, to_col, goal_row, goal_col);
            self.open.push(key(g + h), to as u32);
        }
    }

    pub(super) fn astar<M: CellModel>(
        &mut self,
        model: &M,
        start: usize,
        goal: usize,
        options: &PlanOptions,
    ) -> Result<bool, PlanError> {
        let (rows, cols, diagonal) = (self.rows, self.cols, self.diagonal);
        let (goal_row, goal_col) = (goal / cols, goal % cols);
        let slots = &mut self.slots;
        let open = &mut self.open;
        slots[start] = REACHED; // g = 0
        let h = octile(
            (start / cols).abs_diff(goal_row),
            (start % cols).abs_diff(goal_col),
            diagonal,
        );
        open.push(key(h), start as u32);
        while let Some((_, index)) = open.pop() {
            let index = index as usize;
            let slot = slots[index];
            if slot & CLOSED != 0 {
                continue; // a stale entry: the cell was reached again more cheaply and expanded
            }
            if let Some(limit) = options.max_expansions {
                if self.expansions >= limit {
                    return Err(PlanError::ExpansionLimit { limit });
                }
            }
            slots[index] = slot | CLOSED;
            if index == goal {
                return Ok(true);
            }
            self.expansions += 1;
            let g = f64::from_bits(slot & !FLAGS);
            for_each_neighbour(
                model,
                (rows, cols),
                Cell::at(index, cols),
                options,
                |next, row, col, length, direction| {
                    let old = slots[next];
                    if old & CLOSED != 0 {
                        return;
                    }
                    let bits = (g + length * model.factor(next)).to_bits() & !FLAGS;
                    if old == 0 || bits < old & !FLAGS {
                        slots[next] = bits | REACHED | direction;
                        let h = octile(row.abs_diff(goal_row), col.abs_diff(goal_col), diagonal);
                        open.push(key(f64::from_bits(bits) + h), next as u32);
                    }
                },
            );
        }
        Ok(false)
    }

    /// A* on a 4-connected uniform-cost grid: g and f are integers and, with the Manhattan heuristic,
    /// every push has f equal to the current minimum or 2 more, so the open list is two stacks of
    /// cell indices (a bucket queue) and a cell's state is one byte: see [`REACHED4`]. Ties go
    /// last-in first-out, as in the radix heap.
    pub(super) fn astar_grid4<M: CellModel>(
        &mut self,
        model: &M,
        start: usize,
        goal: usize,
        options: &PlanOptions,
    ) -> Result<bool, PlanError> {
        let (rows, cols) = (self.rows, self.cols);
        let (goal_row, goal_col) = (goal / cols, goal % cols);
        let limit = options.max_expansions.unwrap_or(usize::MAX);
        let slots = &mut self.slots4;
        slots[start] = REACHED4; // g ≡ 0
        let mut current: Vec<u32> = vec![start as u32];
        let mut later: Vec<u32> = Vec::new();
        loop {
            let Some(index) = current.pop() else {
                if later.is_empty() {
                    return Ok(false);
                }
                std::mem::swap(&mut current, &mut later);
                continue;
            };
            let index = index as usize;
            let slot = slots[index];
            if slot & CLOSED4 != 0 {
                continue;
            }
            if self.expansions >= limit {
                return Err(PlanError::ExpansionLimit { limit });
            }
            slots[index] = slot | CLOSED4;
            if index == goal {
                return Ok(true);
            }
            self.expansions += 1;
            let g = ((slot >> 4) + 1) & 15; // the successors' g, modulo 16
                                            // (u32 division: grids have fewer than 2³² cells, and it is several times cheaper than u64's)
            let (row, col) = (
                (index as u32 / cols as u32) as usize,
                (index as u32 % cols as u32) as usize,
            );
            let h = row.abs_diff(goal_row) + col.abs_diff(goal_col);
            for_each_neighbour(
                model,
                (rows, cols),
                Cell { index, row, col },
                options,
                |next, next_row, next_col, _, direction| {
                    let old = slots[next];
                    // the stored g less the new one, modulo 16, in −8..8 (the true difference is within ±4)
                    let better = ((old >> 4).wrapping_sub(g) & 15).wrapping_add(8) & 15;
                    if old & CLOSED4 == 0 && (old == 0 || better > 8) {
                        slots[next] = g << 4 | REACHED4 | direction as u8;
                        // f rises by 1 plus the heuristic's change: 0 (nearer the goal) or 2
                        if next_row.abs_diff(goal_row) + next_col.abs_diff(goal_col) < h {
                            current.push(next as u32);
                        } else {
                            later.push(next as u32);
                        }
                    }
                },
            );
        }
    }

    /// A*'s path from `start` to `goal` by the stored directions, and its cost summed from the start.
    pub(super) fn astar_path<M: CellModel>(
        &self,
        model: &M,
        start: usize,
        goal: usize,
        direction: impl Fn(usize) -> u64,
    ) -> (Vec<usize>, f64) {
        let mut cells = vec![goal];
        let mut steps = Vec::new();
        let mut index = goal;
        while index != start {
            let (delta, length) = direction_delta(direction(index), self.cols);
            steps.push(length * model.factor(index));
            index = index.wrapping_add_signed(-delta);
            cells.push(index);
        }
        cells.reverse();
        // the same additions, in the same order, as the g-costs of an untruncated search
        let cost = steps.iter().rev().fold(0.0, |g, step| g + step);
        (cells, cost)
    }
}
