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
use super::queues::BucketQueue;
use super::search::Search;
use super::{octile, PlanError, PlanOptions};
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

#[inline(always)]
fn cost_of(slot: u32) -> f64 {
    let a = (slot >> A_SHIFT) - 1;
    let b = (slot >> B_SHIFT) & COUNT_MAX;
    a as f64 + b as f64 * SQRT_2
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

/// Asks the cache for `slots[index]` (only a hint: nothing when `index` is outside, or off x86-64).
#[inline(always)]
fn prefetch(slots: &[u32], index: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(slot) = slots.get(index) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch never faults and does not change memory; the address is inside `slots`.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((slot as *const u32).cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (slots, index);
}

impl Search {
    /// The search; `Ok(None)` when a path needs more moves than the 4-byte state holds.
    pub(super) fn astar_canonical<M: CellModel>(
        &mut self,
        model: &M,
        start: usize,
        goal: usize,
        options: &PlanOptions,
    ) -> Result<Option<bool>, PlanError> {
        let (rows, cols) = (self.rows, self.cols);
        let (goal_row, goal_col) = (goal / cols, goal % cols);
        let c = cols as isize;
        let delta: [isize; 8] = [-c, -1, 1, c, -c - 1, -c + 1, c - 1, c + 1];
        let slots = &mut self.slots8;
        let limit = options.max_expansions.unwrap_or(usize::MAX);
        let mut open = BucketQueue::new();
        slots[start] = 1 << A_SHIFT; // a = b = 0
        let h = octile(
            (start / cols).abs_diff(goal_row),
            (start % cols).abs_diff(goal_col),
            true,
        );
        open.push(BucketQueue::key(h), start as u32);
        // A successor whose key ties with the node being expanded would be the very next pop (ties go
        // last-in first-out, and nothing in the queue is below it): the last such one is carried over to
        // the next round instead, skipping its push, its pop and the read of its state. The order of
        // expansions is that of the queue alone.
        let mut carried: Option<(usize, u32, u64)> = None;
        loop {
            let (index, slot, key) = match carried.take() {
                Some(next) => next,
                None => {
                    let Some((key, index)) = open.pop() else { break };
                    let index = index as usize;
                    (index, slots[index], key)
                }
            };
            if slot & CLOSED8 != 0 {
                continue; // a stale entry: the cell was reached again more cheaply and expanded
            }
            if self.expansions >= limit {
                return Err(PlanError::ExpansionLimit { limit });
            }
            slots[index] = slot | CLOSED8;
            if index == goal {
                return Ok(Some(true));
            }
            self.expansions += 1;
            let counts = slot & !0b1111;
            // (u32 division: grids have fewer than 2³² cells, and it is several times cheaper than u64's)
            let (row, col) = (
                (index as u32 / cols as u32) as usize,
                (index as u32 % cols as u32) as usize,
            );
            // the 3 × 3 neighbourhood as a mask of free cells (see `bit`)
            let mut free = 0usize;
            if row > 0 && col > 0 && row + 1 < rows && col + 1 < cols {
                for i in 0..3 {
                    let first = index + i * cols - cols - 1;
                    free |= model.passable_three(first) << (3 * i);
                }
            } else {
                for &(dr, dc) in &MOVES {
                    let (r, c) = (row as isize + dr, col as isize + dc);
                    if r >= 0 && c >= 0 && (r as usize) < rows && (c as usize) < cols {
                        free |= (model.passable(r as usize * cols + c as usize) as usize) << ((dr + 1) * 3 + dc + 1);
                    }
                }
            }
            let parent = if index == start { 8 } else { (slot & 0b111) as usize };
            let mut moves = MOVE_TABLE[parent][free & 0x1ef];
            while moves != 0 {
                let direction = moves.trailing_zeros() as usize;
                moves &= moves - 1;
                let next = index.wrapping_add_signed(delta[direction]);
                let old = slots[next];
                if old & CLOSED8 != 0 {
                    continue;
                }
                let step = if direction >= 4 { 1 << B_SHIFT } else { 1 << A_SHIFT };
                let Some(new) = counts
                    .checked_add(step)
                    .filter(|new| (new >> B_SHIFT) & COUNT_MAX != 0 || direction < 4)
                else {
                    return Ok(None); // a count ran out of bits
                };
                let g = cost_of(new);
                if old == 0 || g < cost_of(old) {
                    let state = new | direction as u32;
                    slots[next] = state;
                    let (dr, dc) = MOVES[direction];
                    let (next_row, next_col) = ((row as isize + dr) as usize, (col as isize + dc) as usize);
                    let h = octile(next_row.abs_diff(goal_row), next_col.abs_diff(goal_col), true);
                    let next_key = BucketQueue::key(g + h);
                    if next_key <= key {
                        // a tie (a key a rounding below counts as one, as the queue would raise it); the state
                        // of the cell beyond it, which its expansion reads next, is asked for now
                        prefetch(slots, next.wrapping_add_signed(delta[direction]));
                        if let Some((earlier, _, earlier_key)) = carried.replace((next, state, key)) {
                            open.push(earlier_key, earlier as u32);
                        }
                    } else {
                        open.push(next_key, next as u32);
                    }
                }
            }
        }
        Ok(Some(false))
    }
}
