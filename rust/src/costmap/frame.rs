//! Where a grid sits in the world, with the convention of the Python package's `nav.maps.frame`: cell
//! (row, col) covers the square whose lower-left corner is `origin + R(yaw)·(col, row)·resolution`, row 0
//! at the bottom (ROS's map convention).

use crate::error::{require_finite, require_positive, ParameterError};

/// `resolution` metres per cell; `origin` = (x, y, yaw) of the lower-left corner of cell (0, 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapFrame {
    pub resolution: f64,
    pub origin: [f64; 3],
    cos: f64,
    sin: f64,
}

impl MapFrame {
    pub fn new(resolution: f64, origin: [f64; 3]) -> Result<Self, ParameterError> {
        require_positive("resolution", resolution)?;
        require_finite("origin", &origin)?;
        Ok(Self {
            resolution,
            origin,
            cos: origin[2].cos(),
            sin: origin[2].sin(),
        })
    }

    /// World (x, y) → map-aligned metres (u along the columns, w along the rows, from cell (0, 0)'s corner).
    #[inline]
    pub fn world_to_map(&self, x: f64, y: f64) -> [f64; 2] {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        [self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy]
    }

    /// Map-aligned metres → world (x, y).
    #[inline]
    pub fn map_to_world(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.origin[0] + self.cos * p[0] - self.sin * p[1],
            self.origin[1] + self.sin * p[0] + self.cos * p[1],
        ]
    }

    /// The (row, col) of the cell holding map-aligned point `p` (may be outside the grid).
    #[inline]
    pub fn cell_of(&self, p: [f64; 2]) -> (i64, i64) {
        (
            (p[1] / self.resolution).floor() as i64,
            (p[0] / self.resolution).floor() as i64,
        )
    }

    /// The map-aligned centre of cell (row, col).
    #[inline]
    pub fn centre_of(&self, row: usize, col: usize) -> [f64; 2] {
        [
            (col as f64 + 0.5) * self.resolution,
            (row as f64 + 0.5) * self.resolution,
        ]
    }

    /// The map's yaw (a world heading minus it is the heading in map-aligned coordinates).
    pub fn yaw(&self) -> f64 {
        self.origin[2]
    }
}
