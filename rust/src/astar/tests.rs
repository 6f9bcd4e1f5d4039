//! The planner's unit tests: move rules, errors, costmaps, the queues, and agreement with Dijkstra.

use super::queues::*;
use super::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Grid from rows of text: '#' blocked, anything else free.
fn parse(rows: &[&str]) -> (Vec<bool>, usize, usize) {
    let cells: Vec<bool> = rows.iter().flat_map(|r| r.chars().map(|c| c == '#')).collect();
    (cells, rows.len(), rows[0].len())
}

fn check_path(path: &Path, blocked: &[bool], cols: usize, start: (usize, usize)) {
    assert_eq!(path.cells[0], start);
    assert_eq!(*path.cells.last().unwrap(), path.goal);
    let mut length = 0.0;
    for pair in path.cells.windows(2) {
        let (dr, dc) = (pair[0].0.abs_diff(pair[1].0), pair[0].1.abs_diff(pair[1].1));
        assert!(dr <= 1 && dc <= 1 && dr + dc > 0, "not a king's move: {pair:?}");
        length += if dr + dc == 2 { SQRT_2 } else { 1.0 };
    }
    for &(r, c) in &path.cells {
        assert!(!blocked[r * cols + c]);
    }
    assert!((length - path.cost).abs() < 1e-9);
}

#[test]
fn straight_line_and_diagonal() {
    let (cells, rows, cols) = parse(&["....", "....", "...."]);
    let grid = Grid::occupancy(&cells, rows, cols).unwrap();
    let path = plan(&grid, (0, 0), (2, 3), &PlanOptions::default()).unwrap();
    assert!((path.cost - (1.0 + 2.0 * SQRT_2)).abs() < 1e-12);
    check_path(&path, &cells, cols, (0, 0));
    let four = PlanOptions {
        diagonal: false,
        ..PlanOptions::default()
    };
    assert_eq!(plan(&grid, (0, 0), (2, 3), &four).unwrap().cost, 5.0);
}

#[test]
fn no_corner_cutting_by_default() {
    let (cells, rows, cols) = parse(&[".#", "#."]);
    let grid = Grid::occupancy(&cells, rows, cols).unwrap();
    assert!(matches!(
        plan(&grid, (0, 0), (1, 1), &PlanOptions::default()),
        Err(PlanError::NoPath { .. })
    ));
    let cut = PlanOptions {
        corner_cutting: true,
        ..PlanOptions::default()
    };
    assert!((plan(&grid, (0, 0), (1, 1), &cut).unwrap().cost - SQRT_2).abs() < 1e-12);
}

#[test]
fn start_equals_goal() {
    let (cells, rows, cols) = parse(&["..", ".."]);
    let grid = Grid::occupancy(&cells, rows, cols).unwrap();
    let path = plan(&grid, (1, 1), (1, 1), &PlanOptions::default()).unwrap();
    assert_eq!(path.cells, vec![(1, 1)]);
    assert_eq!(path.cost, 0.0);
}

#[test]
fn errors_are_typed() {
    let (cells, rows, cols) = parse(&[".#", ".."]);
    let grid = Grid::occupancy(&cells, rows, cols).unwrap();
    let options = PlanOptions::default();
    assert!(matches!(
        plan(&grid, (0, 0), (5, 0), &options),
        Err(PlanError::OutsideMap { which: "goal", .. })
    ));
    assert!(matches!(
        plan(&grid, (0, 1), (1, 1), &options),
        Err(PlanError::Blocked { which: "start", .. })
    ));
    assert!(matches!(
        plan(&grid, (0, 0), (0, 1), &options),
        Err(PlanError::Blocked { which: "goal", .. })
    ));
    let bad = PlanOptions {
        cost_multiplier: f64::NAN,
        ..PlanOptions::default()
    };
    assert!(matches!(
        plan(&grid, (0, 0), (1, 1), &bad),
        Err(PlanError::InvalidArgument(_))
    ));
    assert!(Grid::occupancy(&cells, 3, 2).is_err());
    assert!(Grid::occupancy(&[], 0, 0).is_err());
    let limited = PlanOptions {
        max_expansions: Some(0),
        ..PlanOptions::default()
    };
    assert!(matches!(
        plan(&grid, (0, 0), (1, 1), &limited),
        Err(PlanError::ExpansionLimit { limit: 0 })
    ));
    let jps4 = PlanOptions {
        algorithm: Algorithm::Jps,
        diagonal: false,
        ..PlanOptions::default()
    };
    assert!(matches!(
        plan(&grid, (0, 0), (1, 1), &jps4),
        Err(PlanError::InvalidArgument(_))
    ));
}

#[test]
fn costmap_prefers_cheap_cells_and_blocks_lethal() {
    // the direct row costs 200 per cell; the detour through row 1 is free
    let cells = [0u8, 200, 200, 0, 0, 0, 0, 0, LETHAL, LETHAL, LETHAL, 0];
    let grid = Grid::costmap(&cells, 3, 4).unwrap();
    let path = plan(
        &grid,
        (0, 0),
        (0, 3),
        &PlanOptions {
            diagonal: false,
            ..PlanOptions::default()
        },
    )
    .unwrap();
    assert_eq!(path.cells, vec![(0, 0), (1, 0), (1, 1), (1, 2), (1, 3), (0, 3)]);
    assert_eq!(path.cost, 5.0);
    let unknown = [0u8, UNKNOWN, 0];
    let grid = Grid::costmap(&unknown, 1, 3).unwrap();
    assert!(matches!(
        plan(&grid, (0, 0), (0, 2), &PlanOptions::default()),
        Err(PlanError::NoPath { .. })
    ));
    let allow = PlanOptions {
        allow_unknown: true,
        cost_multiplier: 1.0,
        ..PlanOptions::default()
    };
    assert_eq!(plan(&grid, (0, 0), (0, 2), &allow).unwrap().cost, 3.0);
}

#[test]
fn goal_tolerance_picks_nearest_reachable_cell() {
    let (cells, rows, cols) = parse(&["....#", "...##", "....#"]);
    let grid = Grid::occupancy(&cells, rows, cols).unwrap();
    let options = PlanOptions {
        goal_tolerance: 1.5,
        ..PlanOptions::default()
    };
    let path = plan(&grid, (2, 0), (1, 4), &options).unwrap();
    assert!(path.goal == (0, 3) || path.goal == (2, 3));
    assert_eq!(path.goal, (0, 3), "ties go to the smaller row-major index");
}

/// A small deterministic generator so the test needs no crate.
fn random_grid(rows: usize, cols: usize, density: f64, seed: u64) -> Vec<bool> {
    let mut state = seed;
    (0..rows * cols)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) < density
        })
        .collect()
}

/// Dijkstra over the same move rules, as a reference.
fn dijkstra(cells: &[bool], rows: usize, cols: usize, start: usize, options: &PlanOptions) -> Vec<f64> {
    let model = Occupancy(cells);
    let mut dist = vec![f64::INFINITY; rows * cols];
    let mut heap = BinaryHeap::new();
    dist[start] = 0.0;
    heap.push(Reverse((0.0f64.to_bits(), start)));
    while let Some(Reverse((bits, index))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[index] {
            continue;
        }
        for_each_neighbour(
            &model,
            (rows, cols),
            Cell::at(index, cols),
            options,
            |next, _, _, length, _| {
                if d + length < dist[next] {
                    dist[next] = d + length;
                    heap.push(Reverse(((d + length).to_bits(), next)));
                }
            },
        );
    }
    dist
}

#[test]
fn four_connected_bucket_queue_matches_the_radix_heap_search() {
    // a boolean 4-connected grid takes the u32-state, two-stack search; the same grid as a costmap
    // of 0 and LETHAL takes the general one: same costs, same reachability, same expansion limit
    for seed in 0..6 {
        let (rows, cols) = (30 + 7 * seed, 50 - 3 * seed);
        let cells = random_grid(rows, cols, 0.1 + 0.05 * seed as f64, 100 + seed as u64);
        let costs: Vec<u8> = cells.iter().map(|&b| if b { LETHAL } else { 0 }).collect();
        let grid = Grid::occupancy(&cells, rows, cols).unwrap();
        let costmap = Grid::costmap(&costs, rows, cols).unwrap();
        let free: Vec<usize> = (0..rows * cols).filter(|&i| !cells[i]).collect();
        let four = PlanOptions {
            diagonal: false,
            ..PlanOptions::default()
        };
        for (k, &a) in free.iter().enumerate().step_by(11) {
            let b = free[(k * 31 + 17) % free.len()];
            let (a, b) = ((a / cols, a % cols), (b / cols, b % cols));
            match (plan(&grid, a, b, &four), plan(&costmap, a, b, &four)) {
                (Ok(p), Ok(q)) => {
                    assert_eq!(p.cost, q.cost, "{a:?}->{b:?}");
                    check_path(&p, &cells, cols, a);
                    assert_eq!(p.cells.len() as f64, p.cost + 1.0);
                }
                (Err(PlanError::NoPath { .. }), Err(PlanError::NoPath { .. })) => {}
                other => panic!("{a:?}->{b:?}: {other:?}"),
            }
        }
        let limited = PlanOptions {
            max_expansions: Some(3),
            ..four.clone()
        };
        let far = (free[0] / cols, free[0] % cols);
        let last = *free.last().unwrap();
        let result = plan(&grid, far, (last / cols, last % cols), &limited);
        assert!(
            matches!(
                result,
                Err(PlanError::ExpansionLimit { limit: 3 }) | Err(PlanError::NoPath { .. })
            ),
            "{result:?}"
        );
    }
}

#[test]
fn searches_are_deterministic() {
    // the same input gives the same path, cost and expansions, including among many equal-cost
    // paths (an open grid, 4- and 8-connected, and a costmap)
    let mut cells = random_grid(60, 80, 0.15, 3);
    cells[0] = false;
    cells[60 * 80 - 1] = false;
    let grid = Grid::occupancy(&cells, 60, 80).unwrap();
    let costs: Vec<u8> = random_grid(60, 80, 0.5, 4)
        .iter()
        .map(|&b| if b { 120 } else { 0 })
        .collect();
    let costmap = Grid::costmap(&costs, 60, 80).unwrap();
    let open = vec![false; 60 * 80];
    let open = Grid::occupancy(&open, 60, 80).unwrap();
    for grid in [grid, costmap, open] {
        for diagonal in [false, true] {
            let options = PlanOptions {
                diagonal,
                ..PlanOptions::default()
            };
            let first = plan(&grid, (0, 0), (59, 79), &options).unwrap();
            for _ in 0..3 {
                assert_eq!(plan(&grid, (0, 0), (59, 79), &options).unwrap(), first);
            }
        }
    }
}

#[test]
fn astar_and_jps_match_dijkstra_on_random_grids() {
    for (seed, (rows, cols, density)) in [(10, 10, 0.2), (20, 30, 0.3), (40, 40, 0.35), (25, 60, 0.1)]
        .into_iter()
        .enumerate()
    {
        let cells = random_grid(rows, cols, density, seed as u64 + 1);
        let grid = Grid::occupancy(&cells, rows, cols).unwrap();
        let free: Vec<usize> = (0..rows * cols).filter(|&i| !cells[i]).collect();
        let start = free[0];
        for options in [
            PlanOptions::default(),
            PlanOptions {
                diagonal: false,
                ..PlanOptions::default()
            },
            PlanOptions {
                corner_cutting: true,
                ..PlanOptions::default()
            },
        ] {
            let dist = dijkstra(&cells, rows, cols, start, &options);
            for &goal in free.iter().step_by(7) {
                let s = (start / cols, start % cols);
                let g = (goal / cols, goal % cols);
                let mut algorithms = vec![Algorithm::AStar];
                if options.diagonal && !options.corner_cutting {
                    algorithms.push(Algorithm::Jps);
                }
                for algorithm in algorithms {
                    let result = plan(
                        &grid,
                        s,
                        g,
                        &PlanOptions {
                            algorithm,
                            ..options.clone()
                        },
                    );
                    if dist[goal].is_finite() {
                        let path = result.unwrap();
                        assert!(
                            (path.cost - dist[goal]).abs() < 1e-9,
                            "{algorithm:?} {s:?}->{g:?}: {} vs {}",
                            path.cost,
                            dist[goal]
                        );
                        check_path(&path, &cells, cols, s);
                    } else {
                        assert!(matches!(result, Err(PlanError::NoPath { .. })));
                    }
                }
            }
        }
    }
}

#[test]
fn a_path_longer_than_the_compact_state_holds_falls_back_to_the_full_search() {
    // 20,000 straight moves: more than the 4-byte canonical state counts (2^14 - 1)
    let cells = vec![false; 2 * 20_001];
    let grid = Grid::occupancy(&cells, 2, 20_001).unwrap();
    let path = plan(&grid, (0, 0), (0, 20_000), &PlanOptions::default()).unwrap();
    assert_eq!(path.cost, 20_000.0);
    assert_eq!(path.cells.len(), 20_001);
    // one just within the limit fits: 15,700 straight and 300 diagonal moves
    let cells = vec![false; 16_001 * 301];
    let grid = Grid::occupancy(&cells, 16_001, 301).unwrap();
    let path = plan(&grid, (0, 0), (16_000, 300), &PlanOptions::default()).unwrap();
    let optimum = 15_700.0 + 300.0 * SQRT_2;
    assert!(
        (path.cost - optimum).abs() < 1e-12 * optimum,
        "{} vs {optimum}",
        path.cost
    );
}

#[test]
fn canonical_pruning_keeps_every_cost_optimal_against_dijkstra_on_dense_grids() {
    // dense obstacles force turns everywhere: the forced-neighbour rules carry the search
    for (seed, density) in [(1u64, 0.3), (2, 0.35), (3, 0.4), (4, 0.25)] {
        let (rows, cols) = (40, 50);
        let mut cells = random_grid(rows, cols, density, seed);
        cells[0] = false;
        let options = PlanOptions::default();
        let dist = dijkstra(&cells, rows, cols, 0, &options);
        let grid = Grid::occupancy(&cells, rows, cols).unwrap();
        for goal in (0..rows * cols).step_by(7) {
            let found = plan(&grid, (0, 0), (goal / cols, goal % cols), &options);
            match found {
                Ok(path) => {
                    assert!((path.cost - dist[goal]).abs() < 1e-9, "seed {seed} goal {goal}");
                    check_path(&path, &cells, cols, (0, 0));
                }
                Err(_) => assert!(cells[goal] || dist[goal].is_infinite()),
            }
        }
    }
}

#[test]
fn searches_one_after_another_on_a_thread_find_what_each_finds_alone() {
    // canonical A* keeps its storage on the thread between searches and zeroes only what a search wrote:
    // searches of every outcome on grids of different sizes, in a row, against each one on a fresh thread
    // (a debug build also checks after every search that the whole state is zero again)
    let mut big = random_grid(120, 90, 0.25, 5);
    big[0] = false;
    big[120 * 90 - 1] = false;
    big[60 * 90 + 45] = false;
    let walled: Vec<bool> = (0..30 * 40).map(|i| i % 40 == 20).collect();
    let small = vec![false; 7 * 5];
    let limited = PlanOptions {
        max_expansions: Some(50),
        ..PlanOptions::default()
    };
    let default = PlanOptions::default();
    let cases = [
        (&big, (120, 90), (0, 0), (119, 89), &default),
        (&small, (7, 5), (6, 0), (0, 4), &default),
        (&big, (120, 90), (0, 0), (119, 89), &limited),
        (&walled, (30, 40), (3, 3), (20, 30), &default),
        (&big, (120, 90), (60, 45), (0, 0), &default),
        (&big, (120, 90), (0, 0), (119, 89), &default),
    ];
    let run = |&(cells, (rows, cols), start, goal, options): &(&Vec<bool>, _, _, _, &PlanOptions)| {
        let grid = Grid::occupancy(cells, rows, cols).unwrap();
        format!("{:?}", plan(&grid, start, goal, options))
    };
    let alone: Vec<String> = cases
        .iter()
        .map(|case| std::thread::scope(|scope| scope.spawn(|| run(case)).join().unwrap()))
        .collect();
    let in_a_row: Vec<String> = cases.iter().map(run).collect();
    assert_eq!(alone, in_a_row);
    assert!(alone[0].starts_with("Ok") && alone[2].contains("ExpansionLimit") && alone[3].contains("NoPath"));
}

#[test]
fn radix_heap_pops_like_a_binary_heap_on_monotone_keys() {
    // random interleavings of pushes (keys ≥ the last popped, some equal to it, some far above)
    // and pops, against std's BinaryHeap: the same keys come out in the same order
    let mut state = 7u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        state >> 11
    };
    for round in 0..200 {
        let mut heap = RadixHeap::new();
        let mut reference = BinaryHeap::new();
        let mut last = 0u64;
        for step in 0..(50 + round * 10) {
            if next() % 3 != 0 || reference.is_empty() {
                let key = match next() % 4 {
                    0 => last,
                    1 => last + next() % 8,
                    2 => last + next() % (1 << 20),
                    _ => (last as f64 + (next() % 1000) as f64 * 0.7).to_bits().max(last),
                };
                heap.push(key, step as u32);
                reference.push(Reverse(key));
            } else {
                let (key, _) = heap.pop().unwrap();
                assert_eq!(Reverse(key), reference.pop().unwrap());
                assert!(key >= last);
                last = key;
            }
        }
        while let Some(Reverse(key)) = reference.pop() {
            assert_eq!(heap.pop().unwrap().0, key);
        }
        assert!(heap.pop().is_none());
    }
}

#[test]
fn every_octile_step_of_f_is_a_tie_or_one_of_the_step_queues() {
    use super::canonical::{octile_fixed, DIAGONAL, ONE};
    let queue = StepQueue::new(ONE, DIAGONAL, 0);
    let moves = [(-1, 0), (0, -1), (0, 1), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1)];
    // every relation of a cell to the goal: the signs of the offsets and their difference in size
    for dr in -6isize..=6 {
        for dc in -6isize..=6 {
            let h = octile_fixed(dr.unsigned_abs(), dc.unsigned_abs());
            for (mr, mc) in moves {
                let length = if mr != 0 && mc != 0 { DIAGONAL } else { ONE };
                let next = octile_fixed((dr + mr).unsigned_abs(), (dc + mc).unsigned_abs());
                let step = (length + next).checked_sub(h).expect("a consistent heuristic");
                if step != 0 {
                    assert_eq!(queue.steps[queue.step_of(step)], step, "({dr}, {dc}) by ({mr}, {mc})");
                }
            }
        }
    }
}

#[test]
fn step_queue_pops_f_costs_in_order_and_ties_last_in_first_out() {
    use super::canonical::{DIAGONAL, ONE};
    let mut state = 3u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        state >> 33
    };
    for round in 0..50 {
        let first = next() * ONE;
        let mut queue = StepQueue::new(ONE, DIAGONAL, first);
        let mut reference = BinaryHeap::new();
        let (mut current, mut pushed) = (first, 0u32);
        for _ in 0..(100 + 20 * round) {
            // a node popped at `current` pushes up to three successors, as canonical A* does
            for _ in 0..next() % 4 {
                let which = (next() % 6) as usize;
                pushed += 1;
                if which == 5 {
                    queue.push_tie(pushed);
                    reference.push(Reverse(current));
                } else {
                    let step = queue.steps[which];
                    queue.push(current + step, pushed, queue.step_of(step));
                    reference.push(Reverse(current + step));
                }
            }
            let Some((key, _)) = queue.pop() else {
                assert!(reference.is_empty());
                break;
            };
            assert_eq!(Some(Reverse(key)), reference.pop(), "round {round}");
            assert!(key >= current);
            current = key;
        }
        while let Some((key, _)) = queue.pop() {
            assert_eq!(Some(Reverse(key)), reference.pop());
        }
        assert!(reference.is_empty());
    }
    // ties: the newest first
    let mut queue = StepQueue::new(ONE, DIAGONAL, 0);
    queue.push(queue.steps[3], 1, 3);
    queue.push_tie(2);
    queue.push_tie(3);
    assert_eq!(queue.pop(), Some((0, 3)));
    assert_eq!(queue.pop(), Some((0, 2)));
    assert_eq!(queue.pop(), Some((2 * ONE, 1)));
    assert_eq!(queue.pop(), None);
}

#[test]
fn radix_heap_breaks_ties_last_in_first_out_and_clamps() {
    let mut heap = RadixHeap::new();
    heap.push(5, 0);
    heap.push(9, 1);
    heap.push(5, 2);
    assert_eq!(heap.pop(), Some((5, 2)));
    heap.push(5, 3);
    heap.push(3, 4); // below the last key popped (5): raised to it, as rounding noise
    assert_eq!(heap.pop(), Some((5, 4)));
    assert_eq!(heap.pop(), Some((5, 3)));
    assert_eq!(heap.pop(), Some((5, 0)));
    assert_eq!(heap.pop(), Some((9, 1)));
    assert_eq!(heap.pop(), None);
}

#[test]
fn the_bit_transpose_swaps_rows_and_columns() {
    use super::bits::transpose64;
    let mut state = 11u64;
    let mut rows = [0u64; 64];
    for row in rows.iter_mut() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *row = state;
    }
    let mut transposed = rows;
    transpose64(&mut transposed);
    for (r, row) in rows.iter().enumerate() {
        for (c, column) in transposed.iter().enumerate() {
            assert_eq!(row >> c & 1, column >> r & 1, "({r}, {c})");
        }
    }
}
