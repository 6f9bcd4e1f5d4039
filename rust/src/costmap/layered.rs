//! A layered costmap for a robot that sees obstacles its map does not have: the static layer (the map,
//! inflated once), an obstacle layer of marked cells, and two outputs, both inflated as a whole map
//! would be:
//! - `seen`: the map plus the marked cells: what is known to be there (the blockage check);
//! - `planning`: the map plus every marked obstacle grown by `unseen_margin` (cells within the margin of
//!   a mark are lethal, and the inflation counts from the margin's edge), since an obstacle seen from one
//!   side is assumed to extend that far beyond what the lidar has shown of it (routes).
//!
//! Folding a scan marks the echoes that the map does not explain (farther than `known_margin` from a
//! mapped obstacle, not marked before) and recomputes both outputs only in the window those cells can
//! change: their bounding box grown by the unseen margin and the inflation radius (Nav2's
//! `updateBounds` / `updateCosts`), from one distance transform of the marks there. Marks are never
//! cleared.

use super::edt::{Edt, Window, FAR};
use super::{combine, CostTable, Inflation, MapFrame, LETHAL};
use crate::error::{require_non_negative, ParameterError};

/// Where a scan's beams point, world frame.
#[derive(Debug, Clone, Copy)]
pub enum BeamAngles<'a> {
    /// Beam `i` at `start + i·increment` (a simulated lidar, `sensor_msgs/LaserScan`).
    Regular { start: f64, increment: f64 },
    /// One angle per echo (a spinning device's sweep, placed point by point); as long as the ranges.
    Each(&'a [f64]),
}

impl BeamAngles<'_> {
    fn of(&self, i: usize) -> f64 {
        match self {
            BeamAngles::Regular { start, increment } => start + increment * i as f64,
            BeamAngles::Each(angles) => angles[i],
        }
    }
}

/// A scan in the world frame: echo `i` at `ranges[i]` along `angles` from the sensor at (`x`, `y`); only
/// echoes with `range_min ≤ range ≤ marking_range` are folded in.
#[derive(Debug, Clone, Copy)]
pub struct ScanPoints<'a> {
    pub x: f64,
    pub y: f64,
    pub angles: BeamAngles<'a>,
    pub ranges: &'a [f64],
    pub range_min: f64,
    pub marking_range: f64,
}

/// What a fold did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FoldResult {
    /// Echoes that fell inside the grid within the marking range.
    pub echoes: usize,
    /// Cells marked by this fold.
    pub new_cells: usize,
    /// The cells whose costs were recomputed (None when nothing was marked).
    pub window: Option<Window>,
}

#[derive(Debug, Clone)]
pub struct LayeredCostmap {
    rows: usize,
    cols: usize,
    frame: MapFrame,
    inflation: Inflation,
    table: CostTable,
    /// The planning output's: the cost as if each mark were `unseen_margin` larger.
    grown_table: CostTable,
    base: Vec<u8>,
    static_inflated: Vec<u8>,
    /// An echo in this cell is the mapped obstacle (within `known_margin` of it).
    explained: Vec<bool>,
    marked: Vec<bool>,
    seen: Vec<u8>,
    planning: Vec<u8>,
    marked_count: usize,
    edt: Edt,
    scratch: Vec<usize>,
}

impl LayeredCostmap {
    /// `base`: the static layer's costs (row-major, `rows × cols`: 0 free, [`LETHAL`] obstacle,
    /// `UNKNOWN`), before inflation.
    pub fn new(
        base: Vec<u8>,
        rows: usize,
        cols: usize,
        frame: MapFrame,
        inflation: Inflation,
        known_margin: f64,
        unseen_margin: f64,
    ) -> Result<Self, ParameterError> {
        inflation.validate()?;
        require_non_negative("known_margin", known_margin)?;
        require_non_negative("unseen_margin", unseen_margin)?;
        if rows * cols != base.len() || base.is_empty() {
            return Err(ParameterError::new(
                "costs",
                format!("{} cells do not fill a {rows}×{cols} grid", base.len()),
            ));
        }
        let resolution = frame.resolution;
        let table = CostTable::new(&inflation, resolution);
        let mut edt = Edt::default();
        edt.run(Window::full(rows, cols), cols, |i| base[i] == LETHAL);
        let explained = edt
            .out
            .iter()
            .map(|&d2| d2 < FAR && d2.sqrt() * resolution <= known_margin)
            .collect();
        // the static layer's own inflation, without the cells' own values (combined per output)
        let own_free: Vec<u8> = base.iter().map(|&v| if v == LETHAL { LETHAL } else { 0 }).collect();
        let static_only = super::inflate(&own_free, rows, cols, resolution, &inflation)?;
        let seen: Vec<u8> = base
            .iter()
            .zip(&static_only)
            .map(|(&own, &inflated)| combine(own, inflated, inflation.inflate_unknown))
            .collect();
        Ok(Self {
            rows,
            cols,
            frame,
            inflation,
            table,
            grown_table: CostTable::grown(&inflation, resolution, unseen_margin),
            planning: seen.clone(),
            seen,
            base,
            static_inflated: static_only,
            explained,
            marked: vec![false; rows * cols],
            marked_count: 0,
            edt,
            scratch: Vec::new(),
        })
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn frame(&self) -> &MapFrame {
        &self.frame
    }

    /// The map plus the marked cells, inflated.
    pub fn seen(&self) -> &[u8] {
        &self.seen
    }

    /// The map plus the marked obstacles grown by the unseen margin, inflated.
    pub fn planning(&self) -> &[u8] {
        &self.planning
    }

    pub fn marked(&self) -> &[bool] {
        &self.marked
    }

    /// Whether an echo in cell `index` (row-major) is the mapped obstacle.
    pub fn explained(&self, index: usize) -> bool {
        self.explained[index]
    }

    pub fn marked_count(&self) -> usize {
        self.marked_count
    }

    /// Whether any of the world points (a path's samples) lies on a cell of `seen` that is inscribed, lethal
    /// or unknown; points outside the grid count as the nearest cell on its border.
    pub fn blocked(&self, xs: &[f64], ys: &[f64]) -> bool {
        xs.iter().zip(ys).any(|(&x, &y)| {
            let (row, col) = self.frame.cell_of(self.frame.world_to_map(x, y));
            let row = row.clamp(0, self.rows as i64 - 1) as usize;
            let col = col.clamp(0, self.cols as i64 - 1) as usize;
            self.seen[row * self.cols + col] >= super::INSCRIBED
        })
    }

    /// Folds a scan in (see the module documentation). With [`BeamAngles::Each`], the angles must be as many
    /// as the ranges (the binding checks it).
    pub fn fold_scan(&mut self, scan: &ScanPoints<'_>) -> FoldResult {
        if let BeamAngles::Each(angles) = scan.angles {
            assert_eq!(angles.len(), scan.ranges.len(), "one angle per range");
        }
        let mut cells = std::mem::take(&mut self.scratch);
        cells.clear();
        let mut echoes = 0;
        for (i, &range) in scan.ranges.iter().enumerate() {
            if !(range.is_finite() && range >= scan.range_min && range <= scan.marking_range) {
                continue;
            }
            let angle = scan.angles.of(i);
            let p = self
                .frame
                .world_to_map(scan.x + range * angle.cos(), scan.y + range * angle.sin());
            let (row, col) = self.frame.cell_of(p);
            if row < 0 || col < 0 || row as usize >= self.rows || col as usize >= self.cols {
                continue;
            }
            echoes += 1;
            cells.push(row as usize * self.cols + col as usize);
        }
        let mut result = self.fold_cells_indexed(&mut cells);
        result.echoes = echoes;
        self.scratch = cells;
        result
    }

    /// Marks cells (row, col) outside the grid are skipped, like echoes the map explains.
    pub fn fold_cells(&mut self, cells: &[(i64, i64)]) -> FoldResult {
        let mut indices: Vec<usize> = cells
            .iter()
            .filter(|&&(r, c)| r >= 0 && c >= 0 && (r as usize) < self.rows && (c as usize) < self.cols)
            .map(|&(r, c)| r as usize * self.cols + c as usize)
            .collect();
        let echoes = indices.len();
        let mut result = self.fold_cells_indexed(&mut indices);
        result.echoes = echoes;
        result
    }

    fn fold_cells_indexed(&mut self, cells: &mut Vec<usize>) -> FoldResult {
        cells.retain(|&i| !self.explained[i] && !self.marked[i]);
        cells.sort_unstable();
        cells.dedup();
        if cells.is_empty() {
            return FoldResult {
                echoes: 0,
                new_cells: 0,
                window: None,
            };
        }
        let cols = self.cols;
        let mut bbox = Window {
            row0: usize::MAX,
            row1: 0,
            col0: usize::MAX,
            col1: 0,
        };
        for &i in cells.iter() {
            self.marked[i] = true;
            let (r, c) = (i / cols, i % cols);
            bbox.row0 = bbox.row0.min(r);
            bbox.row1 = bbox.row1.max(r + 1);
            bbox.col0 = bbox.col0.min(c);
            bbox.col1 = bbox.col1.max(c + 1);
        }
        self.marked_count += cells.len();
        let window = self.update(bbox);
        FoldResult {
            echoes: 0,
            new_cells: cells.len(),
            window: Some(window),
        }
    }

    /// Recomputes both outputs where marks inside `bbox` can change them; returns that window.
    fn update(&mut self, bbox: Window) -> Window {
        let (rows, cols) = (self.rows, self.cols);
        let reach = self.grown_table.reach.max(self.table.reach);
        // the costs change within `reach` of a new mark, and depend on the marks within `reach` of a cell
        let out = bbox.grown(reach, rows, cols);
        let marks_window = out.grown(reach, rows, cols);
        let marked = &self.marked;
        self.edt.run_within(marks_window, cols, reach, |i| marked[i]);
        let inflate_unknown = self.inflation.inflate_unknown;
        let width = marks_window.cols();
        for r in out.row0..out.row1 {
            let distances = &self.edt.out[(r - marks_window.row0) * width..];
            for c in out.col0..out.col1 {
                let i = r * cols + c;
                let d2 = distances[c - marks_window.col0];
                let statics = self.static_inflated[i];
                let own = if self.marked[i] { LETHAL } else { self.base[i] };
                self.seen[i] = combine(own, statics.max(self.table.cost(d2)), inflate_unknown);
                let grown = self.grown_table.cost(d2);
                let own = if grown == LETHAL { LETHAL } else { self.base[i] };
                self.planning[i] = combine(own, statics.max(grown), inflate_unknown);
            }
        }
        out
    }
}
