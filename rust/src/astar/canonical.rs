//! Canonical A* on 8-connected uniform-cost grids without corner cutting (Sturtevant & Rabin 2016,
//! "Canonical Orderings on Grids"): A* whose successors are pruned by Jump Point Search's rules, one step at a
//! time instead of jumping.
//!
//! Of the paths of equal length between two cells, the canonical one moves diagonally first, so a cell
//! reached by a diagonal move continues only diagonally or along that diagonal's two straight components,
//! and a cell reached by a straight move only straight on, unless a blocked cell beside the move forces a
//! turn (the neighbour beside it, and the diagonal past it, cannot then be reached diagonally first). A
//! shortest path that is canonical always exists, so the search stays optimal; each expansion offers 1–3
//! neighbours instead of up to 8, which halves the work on the open list and the per-cell state.

use super::cells::CellModel;
use super::queues::StepQueue;
use super::search::Search;
use super::{PlanError, PlanOptions};
use std::f64::consts::SQRT_2;

/// Canonical A* keeps one `u32` per cell: the move that reached it (bits 0–2), closed (bit 3), and its
/// g-cost `a + b√2` exactly, as the counts of straight (`a`) and diagonal (`b`) moves: `b` in bits 4–17,
/// `a + 1` in bits 18–31 (0 there: never reached). Half the memory of the 8-byte state, and exact: two
/// costs `a + b√2` with counts below 2¹⁴ that differ do so by far more than f64 rounding, so comparing them
/// as f64 orders them exactly. A path needing more moves than that gives up, and the 8-byte A* runs instead.
pub(super) const A_SHIFT: u32 = 18;
const B_SHIFT: u32 = 4;
const COUNT_MAX: u32 = (1 << 14) - 1;
const CLOSED8: u32 = 1 << 3;

/// Costs in fixed point, 2³² to a straight move: g = a + b√2 as `a·ONE + b·DIAGONAL`, exact in u64 for the
/// counts a 4-byte state holds, and ordered as the real costs are: two distinct costs a + b√2 with |Δb| < 2¹⁵
/// differ by more than 1/(3·2¹⁵) (√2's continued fraction), far above the 2⁻³² rounding of √2 times |Δb|.
pub(super) const ONE: u64 = 1 << 32;
pub(super) const DIAGONAL: u64 = 6_074_001_000; // √2·2³², rounded
/// The largest key (f-cost, the open list's keys being those of [`cost_of`]) of a node whose successors' counts
/// surely fit: a ≤ g ≤ f and b < g, so with f ≤ 2¹⁴ − 3 both stay below 2¹⁴ − 2.
const COUNTS_SAFE: u64 = (COUNT_MAX - 2) as u64 * ONE;

/// The g-cost of a state; of the all-zero state of a cell never reached, more than any path's (a wraps to
/// 2³² − 1), so that a first path to a cell needs no test of its own.
#[inline(always)]
fn cost_of(slot: u32) -> u64 {
    let a = (slot >> A_SHIFT).wrapping_sub(1);
    let b = (slot >> B_SHIFT) & COUNT_MAX;
    a as u64 * ONE + b as u64 * DIAGONAL
}

/// The octile distance of cells `dr` rows and `dc` columns apart, in the fixed point of [`cost_of`].
#[inline(always)]
pub(super) fn octile_fixed(dr: usize, dc: usize) -> u64 {
    (dr + dc) as u64 * ONE - dr.min(dc) as u64 * (2 * ONE - DIAGONAL)
}

/// Rows of the padded grid and state are `1 << padded_shift(cols)` apart: the grid's columns and a blocked
/// one on either side (see [`Padded`]).
pub(super) fn padded_shift(cols: usize) -> u32 {
    (cols + 2).next_power_of_two().trailing_zeros()
}

/// The padded length of a grid of `rows` rows: a blocked row above and below.
pub(super) fn padded_len(rows: usize, cols: usize) -> usize {
    (rows + 2) << padded_shift(cols)
}

/// The grid as canonical A* reads it, in a frame of blocked cells with rows a power of two apart (so that a
/// cell's row and column are a shift and a mask of its index, and every cell of the grid has its 3 × 3
/// neighbourhood inside): per cell, which of its 8 neighbours are free (see [`octet`]), so that an
/// expansion reads its neighbourhood in one byte rather than a byte from each of three rows.
struct Padded {
    octets: Vec<u8>,
    shift: u32,
}

impl Padded {
    /// The padded grid of `model`'s `rows × cols` cells, in `octets` (reused storage: every byte is written).
    fn new<M: CellModel>(model: &M, rows: usize, cols: usize, mut octets: Vec<u8>) -> Self {
        let shift = padded_shift(cols);
        let width = 1 << shift;
        // (the bytes already there are overwritten below, so only new ones are zeroed, and fresh storage comes
        // zeroed from the allocator: for a large grid, pages the system maps zeroed rather than a memset)
        let len = padded_len(rows, cols);
        if octets.capacity() < len {
            octets = vec![0; len];
        } else {
            octets.truncate(len);
            octets.resize(len, 0);
        }
        // Three rows of the grid's free cells as 0xff (free) or 0, with a blocked cell at either end: the row
        // above the one being filled, the row, the one below. Per column, the octet bits its cells stand for
        // (those of the row above, of the row, of the row below: `ABOVE`, `BESIDE`, `BELOW`); each cell's
        // octet takes from the columns left of it, its own and right of it the bits of that side. Masks and
        // ors only, two passes over a row instead of eight shifted reads of bytes (SSE2 has no byte shift).
        const ABOVE: u8 = 0b0000_0111;
        const BESIDE: u8 = 0b0001_1000;
        const BELOW: u8 = 0b1110_0000;
        const LEFT: u8 = 0b0010_1001;
        const CENTRE: u8 = 0b0100_0010;
        const RIGHT: u8 = 0b1001_0100;
        let mut lines = [vec![0u8; cols + 2], vec![0u8; cols + 2], vec![0u8; cols + 2]];
        let mut columns = vec![0u8; cols + 2];
        let fill = |line: &mut [u8], row: usize| {
            model.passable_row(row * cols, &mut line[1..=cols]);
            for cell in &mut line[1..=cols] {
                *cell = cell.wrapping_neg();
            }
        };
        if rows > 0 {
            fill(&mut lines[1], 0);
        }
        for row in 0..rows {
            let below = &mut lines[(row + 2) % 3];
            if row + 1 < rows {
                fill(below, row + 1);
            } else {
                below.fill(0);
            }
            let [up, here, down] = [&lines[row % 3], &lines[(row + 1) % 3], &lines[(row + 2) % 3]];
            let (up, here, down) = (&up[..cols + 2], &here[..cols + 2], &down[..cols + 2]);
            for (j, column) in columns.iter_mut().enumerate() {
                *column = (up[j] & ABOVE) | (here[j] & BESIDE) | (down[j] & BELOW);
            }
            let out = &mut octets[(row + 1) << shift..][..width];
            // slices of one length, so that the loop has no bounds checks and vectorises
            let (left, centre, right) = (&columns[..cols], &columns[1..=cols], &columns[2..cols + 2]);
            for (k, cell) in out[1..=cols].iter_mut().enumerate() {
                *cell = (left[k] & LEFT) | (centre[k] & CENTRE) | (right[k] & RIGHT);
            }
            out[0] = 0;
            out[cols + 1..].fill(0);
        }
        octets[..width].fill(0);
        octets[(rows + 1) << shift..].fill(0);
        Self { octets, shift }
    }

    #[inline(always)]
    fn index(&self, row: usize, col: usize) -> usize {
        (row + 1) << self.shift | (col + 1)
    }

    /// Whether `index` is a cell of the grid, not of the frame.
    fn interior(&self, index: usize) -> bool {
        let (row, col) = (index >> self.shift, index & ((1 << self.shift) - 1));
        row >= 1 && (row + 1) << self.shift < self.octets.len() && col >= 1 && col + 1 < 1 << self.shift
    }

    /// Asks the cache for the neighbourhood of the cell at `index` (any index: only a hint).
    #[inline(always)]
    fn prefetch(&self, index: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            // SAFETY: as in the free function `prefetch`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(self.octets.as_ptr().wrapping_add(index).cast()) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = index;
    }

    /// The free neighbours of the cell at `index` (see [`octet`]), a cell of the grid.
    #[inline(always)]
    fn neighbourhood(&self, index: usize) -> usize {
        debug_assert!(index < self.octets.len());
        // SAFETY: the search asks only for cells of the grid (see `State`), inside the padded layout.
        unsafe { *self.octets.get_unchecked(index) as usize }
    }
}

/// The 8-bit neighbourhood of a 9-bit one (bits from [`bit`]): the centre's bit 4 left out, the bits above it
/// moved down by one.
const fn octet(free: usize) -> usize {
    (free & 0b1111) | (free >> 5) << 4
}

/// (row step, column step) of each move, numbered as in `cells::direction_delta`.
const MOVES: [(isize, isize); 8] = [(-1, 0), (0, -1), (0, 1), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1)];

/// The move numbered for a step (dr, dc) ∈ {−1, 0, 1}², not both 0.
const fn move_of(dr: isize, dc: isize) -> usize {
    const TABLE: [[usize; 3]; 3] = [[4, 0, 5], [1, 8, 2], [6, 3, 7]];
    TABLE[(dr + 1) as usize][(dc + 1) as usize]
}

/// Bit of the 3 × 3 neighbourhood mask for the cell (dr, dc) from the centre.
const fn bit(dr: isize, dc: isize) -> u16 {
    1 << ((dr + 1) * 3 + dc + 1)
}

/// `MOVE_TABLE[parent][free]`: the moves to try (bit m: move m) out of a cell reached by move `parent` (8:
/// the start) whose neighbourhood has the free cells `free` (bits from [`bit`]): legal moves (no corner
/// cutting) that a canonical path can take. Computed at compile time.
const MOVE_TABLE: [[u8; 512]; 9] = move_table();

/// [`MOVE_TABLE`] by the 8-bit neighbourhood of [`Padded`]: entry `parent << 8 | octet`.
const MOVES_BY_OCTET: [u8; 9 * 256] = moves_by_octet();

const fn moves_by_octet() -> [u8; 9 * 256] {
    let mut table = [0u8; 9 * 256];
    let mut parent = 0;
    while parent < 9 {
        let mut free = 0;
        while free < 512 {
            if free & 1 << 4 == 0 {
                table[parent << 8 | octet(free)] = MOVE_TABLE[parent][free];
            }
            free += 1;
        }
        parent += 1;
    }
    table
}

const fn at(free: usize, dr: isize, dc: isize) -> bool {
    free as u16 & bit(dr, dc) != 0
}

const fn move_table() -> [[u8; 512]; 9] {
    let mut table = [[0u8; 512]; 9];
    let mut free = 0usize;
    while free < 512 {
        // legal moves: a free target, and for a diagonal both cells beside it free
        let mut legal = 0u8;
        let mut m = 0;
        while m < 8 {
            let (dr, dc) = MOVES[m];
            if at(free, dr, dc) && (dr == 0 || dc == 0 || (at(free, dr, 0) && at(free, 0, dc))) {
                legal |= 1 << m;
            }
            m += 1;
        }
        table[8][free] = legal;
        let mut parent = 0;
        while parent < 8 {
            let (dr, dc) = MOVES[parent];
            let mut moves = 0u8;
            if dr != 0 && dc != 0 {
                moves |= 1 << move_of(dr, 0) | 1 << move_of(0, dc) | 1 << move_of(dr, dc);
            } else {
                moves |= 1 << move_of(dr, dc);
                // the sides of a straight move: forced where the cell behind the side is blocked
                let sides = [(dc, dr), (-dc, -dr)];
                let mut k = 0;
                while k < 2 {
                    let (sr, sc) = sides[k];
                    if at(free, sr, sc) && !at(free, sr - dr, sc - dc) {
                        moves |= 1 << move_of(sr, sc) | 1 << move_of(sr + dr, sc + dc);
                    }
                    k += 1;
                }
            }
            table[parent][free] = moves & legal;
            parent += 1;
        }
        free += 1;
    }
    table
}

/// Asks the cache for `slots[index]` (only a hint: nothing off x86-64).
#[inline(always)]
fn prefetch(slots: &[u32], index: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch never faults and does not change memory, whatever the address (computed with
        // wrapping arithmetic, so never dereferenced or offset out of bounds).
        unsafe { _mm_prefetch::<_MM_HINT_T0>(slots.as_ptr().wrapping_add(index).cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (slots, index);
}

/// The state of canonical A* in the padded layout, read and written without bounds checks: every index the
/// search computes is a cell of the grid (the start, the goal, or a free cell one legal move from a cell of
/// the grid, and the frame around the grid is blocked) and so inside the layout, which `new` checks that
/// the state covers. (The checks and the registers their bounds held were an eighth of the loop's
/// instructions, measured with cachegrind.)
struct State<'a> {
    slots: &'a mut [u32],
}

impl<'a> State<'a> {
    fn new(slots: &'a mut [u32], grid: &Padded, (start, goal): (usize, usize)) -> Self {
        assert!(slots.len() >= grid.octets.len(), "the state covers the padded grid");
        let inside = |index: usize| grid.octets.get(index).is_some() && grid.interior(index);
        assert!(inside(start) && inside(goal), "start and goal are cells of the grid");
        Self { slots }
    }

    #[inline(always)]
    fn get(&self, index: usize) -> u32 {
        debug_assert!(index < self.slots.len());
        // SAFETY: an index of the search is inside the padded layout, which the slots cover (see `State`).
        unsafe { *self.slots.get_unchecked(index) }
    }

    #[inline(always)]
    fn set(&mut self, index: usize, slot: u32) {
        debug_assert!(index < self.slots.len());
        // SAFETY: as in `get`.
        unsafe { *self.slots.get_unchecked_mut(index) = slot };
    }
}

/// Canonical A* from `start` to `goal` (indices of the padded layout) over `grid`, its state in `slots`; at
/// most `limit` expansions, counted in `expansions`; `highest` is set to the highest key popped (the keys popped
/// never decrease), which bounds where the search wrote (see [`clear`]). Out of line and apart from the `Search`, so that the
/// loop's few live values (the node, its key, the one carried over, the queue) stay in registers.
#[inline(never)]
fn search_padded(
    grid: &Padded,
    slots: &mut [u32],
    (start, goal): (usize, usize),
    limit: usize,
    expansions: &mut usize,
    highest: &mut u64,
) -> Outcome {
    let mut state = State::new(slots, grid, (start, goal));
    let shift = grid.shift;
    let mask = (1usize << shift) - 1;
    let (goal_row, goal_col) = (goal >> shift, goal & mask);
    let h = |index: usize| octile_fixed((index >> shift).abs_diff(goal_row), (index & mask).abs_diff(goal_col));
    let stride = 1isize << shift;
    let delta: [isize; 8] = [-stride, -1, 1, stride, -stride - 1, -stride + 1, stride - 1, stride + 1];
    let mut open = StepQueue::new(ONE, DIAGONAL, h(start));
    *highest = h(start);
    if limit == 0 {
        return Outcome::ExpansionLimit;
    }
    // The start's expansion: every legal move (it has no parent to prune by), the successors pushed in the
    // order of the moves, as every later expansion pushes them.
    state.set(start, 1 << A_SHIFT | CLOSED8); // a = b = 0
    if start == goal {
        return Outcome::Found;
    }
    *expansions = 1;
    let mut moves = MOVES_BY_OCTET[8 << 8 | grid.neighbourhood(start)];
    while moves != 0 {
        let direction = moves.trailing_zeros() as usize & 7;
        moves &= moves - 1;
        let next = start.wrapping_add_signed(delta[direction]);
        let (g, counts) = if direction >= 4 {
            (DIAGONAL, 1 << B_SHIFT)
        } else {
            (ONE, 1 << A_SHIFT)
        };
        state.set(next, ((1 << A_SHIFT) + counts) | direction as u32);
        let f = g + h(next);
        match f - open.current() {
            0 => open.push_tie(next as u32),
            step => open.push(f, next as u32, open.step_of(step)),
        }
    }
    // A successor whose key ties with the node being expanded would be the very next pop (ties go
    // last-in first-out, and nothing in the queue is below it): the last such one is carried over to
    // the next round instead, skipping its push, its pop and the read of its state. The order of
    // expansions is that of the queue alone. (`NONE`: nothing carried.)
    const NONE: usize = usize::MAX;
    let (mut carried, mut carried_slot) = (NONE, 0u32);
    let mut key = h(start);
    let mut done = 1;
    loop {
        let (index, slot) = if carried != NONE {
            (std::mem::replace(&mut carried, NONE), carried_slot)
        } else {
            let Some((popped, index)) = open.pop() else {
                (*expansions, *highest) = (done, key);
                return Outcome::Exhausted;
            };
            let index = index as usize;
            // the likely next pop's state and neighbourhood are asked for while this one is expanded
            let hint = open.hint();
            prefetch(state.slots, hint);
            grid.prefetch(hint);
            // and the rows of its successors' states
            prefetch(state.slots, hint.wrapping_add_signed(-stride));
            prefetch(state.slots, hint.wrapping_add_signed(stride));
            let slot = state.get(index);
            if slot & CLOSED8 != 0 {
                continue; // a stale entry: the cell was reached again more cheaply and expanded
            }
            key = popped;
            (index, slot)
        };
        if done == limit {
            (*expansions, *highest) = (done, key);
            return Outcome::ExpansionLimit;
        }
        state.set(index, slot | CLOSED8);
        if index == goal {
            (*expansions, *highest) = (done, key);
            return Outcome::Found;
        }
        done += 1;
        // a successor's count would not fit its bits (checked once here rather than per move, and only where
        // the f-cost, which bounds g, allows it)
        if key > COUNTS_SAFE && (slot >> A_SHIFT == COUNT_MAX || (slot >> B_SHIFT) & COUNT_MAX == COUNT_MAX) {
            (*expansions, *highest) = (done, key);
            return Outcome::Overflow;
        }
        let g = cost_of(slot);
        let counts = slot & !0b1111;
        let mut moves = MOVES_BY_OCTET[((slot & 0b111) as usize) << 8 | grid.neighbourhood(index)];
        while moves != 0 {
            let direction = moves.trailing_zeros() as usize & 7;
            moves &= moves - 1;
            let next = index.wrapping_add_signed(delta[direction]);
            let old = state.get(next);
            // (no test of the closed flag: no move improves on a closed cell's g, since the f-costs popped never
            // decrease and the heuristic is consistent, so the test of the cost below rejects it, and one
            // unpredictable branch less makes the loop ~2 % faster)
            let (next_g, step) = if direction >= 4 {
                (g + DIAGONAL, 1 << B_SHIFT)
            } else {
                (g + ONE, 1 << A_SHIFT)
            };
            // (a cell never reached, all zero, costs more than any path: see `cost_of`)
            if next_g < cost_of(old) {
                let reached = (counts + step) | direction as u32;
                state.set(next, reached);
                let next_key = next_g + h(next);
                if next_key == key {
                    // a tie (the costs are exact, and never below with a consistent heuristic); the state of the
                    // cell beyond it, which its expansion reads next, is asked for now
                    prefetch(state.slots, next.wrapping_add_signed(delta[direction]));
                    if carried != NONE {
                        open.push_tie(carried as u32);
                    }
                    (carried, carried_slot) = (next, reached);
                } else {
                    open.push(next_key, next as u32, open.step_of(next_key - key));
                }
            }
        }
    }
}

/// How a search over the padded grid ended.
enum Outcome {
    Found,
    Exhausted,
    /// A path needs more moves than the 4-byte state counts.
    Overflow,
    ExpansionLimit,
}

/// The storage of canonical A*, kept by each thread between searches: the padded grid's bytes (every one
/// rewritten by the next search) and the state, all zero between searches, a search zeroing what it wrote
/// (see [`clear`]). Allocated afresh for every search, the state was zeroed whole, 4 MB on a 1000 × 1000 grid
/// (0.2–0.27 ms of a 9 ms search, bound by the memory's bandwidth), where a search from corner to corner of
/// the random 1000 × 1000 benchmark grid writes half of it.
#[derive(Default)]
struct Scratch {
    octets: Vec<u8>,
    slots: Vec<u32>,
}

/// The most memory a thread keeps for the next search: a 2000 × 2000 grid's padded grid and state (20 MB) and
/// less. Beyond that a thread would hold on to a large share of the memory for good after one plan on a big
/// map (80 MB after a 4000 × 4000 one), and such a search takes long enough that its allocation is a small
/// part of it.
const SCRATCH_MAX_BYTES: usize = 32 << 20;

thread_local! {
    static SCRATCH: std::cell::Cell<Scratch> = const {
        std::cell::Cell::new(Scratch { octets: Vec::new(), slots: Vec::new() })
    };
}

/// Zeroes every slot that a search from `start` to `goal` (padded indices) whose keys popped stayed at or below
/// `highest` can have written, and few others, in the layout of `grid` (of `rows × cols` cells).
///
/// A cell the search wrote is the start, a cell it expanded or a neighbour of one. An expanded cell x had
/// f(x) = g(x) + h(x) ≤ `highest`, and g(x) ≥ d(start, x) for the octile distance d (in the fixed point of
/// [`octile_fixed`], a metric), so F(x) = d(start, x) + d(x, goal) ≤ `highest`, and a neighbour y, a move
/// away, has F(y) ≤ `highest` + 2 · DIAGONAL. Along a row F is convex and piecewise linear, with kinks where
/// a column is that of the start or goal or as many columns from it as rows; where it is not at its minimum it
/// changes by at least 2 − √2 per column (the least nonzero sum of two slopes ±1, ±(√2 − 1)). So the cells of a
/// row with F ≤ bound are within (bound − min F) / (2 − √2) columns of the row's minimisers.
fn clear(slots: &mut [u32], (grid, rows, cols): (&Padded, usize, usize), (start, goal): (usize, usize), highest: u64) {
    let shift = grid.shift;
    let mask = (1usize << shift) - 1;
    let ((start_row, start_col), (goal_row, goal_col)) = ((start >> shift, start & mask), (goal >> shift, goal & mask));
    let bound = highest.saturating_add(2 * DIAGONAL);
    let slope = 2 * ONE - DIAGONAL;
    for row in 1..=rows {
        let (to_start, to_goal) = (row.abs_diff(start_row), row.abs_diff(goal_row));
        let f = |col: usize| {
            octile_fixed(to_start, col.abs_diff(start_col)) + octile_fixed(to_goal, col.abs_diff(goal_col))
        };
        if (to_start + to_goal) as u64 * ONE > bound {
            continue; // (a quick test: d is at least the row distance)
        }
        // the kinks and the ends of the row (padded columns 1 ..= cols)
        let kinks = [
            start_col.saturating_sub(to_start),
            start_col,
            start_col + to_start,
            goal_col.saturating_sub(to_goal),
            goal_col,
            goal_col + to_goal,
        ];
        let (mut least, mut first, mut last) = (u64::MAX, 0, 0);
        for col in kinks.into_iter().map(|col| col.clamp(1, cols)).chain([1, cols]) {
            let value = f(col);
            if value < least {
                (least, first, last) = (value, col, col);
            } else if value == least {
                (first, last) = (first.min(col), last.max(col));
            }
        }
        if least > bound {
            continue;
        }
        let reach = ((bound - least) / slope) as usize;
        let (from, to) = (first.saturating_sub(reach).max(1), (last + reach).min(cols));
        slots[row << shift | from..=row << shift | to].fill(0);
    }
    debug_assert!(
        slots.iter().all(|&slot| slot == 0),
        "a slot written outside the bound of `clear`"
    );
}

/// What [`Search::astar_canonical`] found.
pub(super) enum Canonical {
    /// The cells from start to goal (indices of the grid) and the path's cost.
    Path(Vec<usize>, f64),
    NoPath,
    /// A path needs more moves than the 4-byte state counts: the 8-byte A* has to search instead.
    Overflow,
}

impl Search {
    /// The search, and the path it found.
    pub(super) fn astar_canonical<M: CellModel>(
        &mut self,
        model: &M,
        start: usize,
        goal: usize,
        options: &PlanOptions,
    ) -> Result<Canonical, PlanError> {
        let (rows, cols) = (self.rows, self.cols);
        let Scratch { octets, mut slots } = SCRATCH.take();
        let grid = Padded::new(model, rows, cols, octets);
        if slots.len() < grid.octets.len() {
            slots = vec![0; grid.octets.len()];
        }
        let padded = (
            grid.index(start / cols, start % cols),
            grid.index(goal / cols, goal % cols),
        );
        let limit = options.max_expansions.unwrap_or(usize::MAX);
        let (mut expansions, mut highest) = (0, 0);
        let outcome = search_padded(
            &grid,
            &mut slots,
            padded,
            limit.saturating_sub(self.expansions),
            &mut expansions,
            &mut highest,
        );
        self.expansions += expansions;
        let found = match outcome {
            Outcome::Found => {
                let (cells, cost) = canonical_path(&slots, cols, start, goal);
                Ok(Canonical::Path(cells, cost))
            }
            Outcome::Exhausted => Ok(Canonical::NoPath),
            Outcome::Overflow => Ok(Canonical::Overflow),
            Outcome::ExpansionLimit => Err(PlanError::ExpansionLimit { limit }),
        };
        // (storage too large to keep is dropped without clearing it)
        if grid.octets.capacity() + 4 * slots.capacity() <= SCRATCH_MAX_BYTES {
            clear(&mut slots, (&grid, rows, cols), padded, highest);
            SCRATCH.set(Scratch {
                octets: grid.octets,
                slots,
            });
        }
        found
    }
}

/// The path canonical A* found from `start` to `goal` (indices of the grid, not the padded layout) by the moves
/// stored in `slots`, and its cost summed from the start.
fn canonical_path(slots: &[u32], cols: usize, start: usize, goal: usize) -> (Vec<usize>, f64) {
    let shift = padded_shift(cols);
    let padded = |index: usize| (index / cols + 1) << shift | (index % cols + 1);
    let unpadded = |index: usize| ((index >> shift) - 1) * cols + (index & ((1 << shift) - 1)) - 1;
    let c = 1isize << shift;
    let delta: [isize; 8] = [-c, -1, 1, c, -c - 1, -c + 1, c - 1, c + 1];
    let (start, mut index) = (padded(start), padded(goal));
    let mut cells = vec![unpadded(index)];
    let mut steps = Vec::new();
    while index != start {
        let direction = (slots[index] & 0b111) as usize;
        steps.push(if direction >= 4 { SQRT_2 } else { 1.0 });
        index = index.wrapping_add_signed(-delta[direction]);
        cells.push(unpadded(index));
    }
    cells.reverse();
    // the same additions, in the same order, as the g-costs of the other searches
    (cells, steps.iter().rev().fold(0.0, |g, step| g + step))
}
