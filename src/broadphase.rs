//! A uniform grid over the static solids (boxes, then trucks), built once per scenario.
//! Each cell lists, in index order, the solids within some range of any point of the
//! cell, so a query near a point only looks at those. The lists are exact supersets of
//! what the range test admits, so using the grid never changes a result; the WGSL kernels
//! simply test every solid.

use crate::layout::{StaticBox, Truck};

/// Side of a grid cell, cm.
pub const GRID_CELL: i32 = 1000;

#[derive(Clone, Debug)]
pub struct SolidGrid {
    nx: i32,
    ny: i32,
    /// `ids[offsets[c]..offsets[c + 1]]` are the solids near cell c: box indices, then
    /// `boxes.len() + truck index`.
    offsets: Vec<u32>,
    ids: Vec<u32>,
}

impl SolidGrid {
    /// Lists, for every cell, the solids that come within `range` of the cell.
    pub fn new(floor_w: i32, floor_h: i32, boxes: &[StaticBox], trucks: &[Truck], range: i32) -> Self {
        let nx = (floor_w + GRID_CELL - 1) / GRID_CELL;
        let ny = (floor_h + GRID_CELL - 1) / GRID_CELL;
        let rects = boxes.iter().map(|b| (b.x0, b.y0, b.x1, b.y1)).chain(trucks.iter().map(|t| (t.x0, t.y0, t.x1, t.y1)));
        let rects: Vec<_> = rects.collect();
        let mut offsets = vec![0u32];
        let mut ids = vec![];
        for cy in 0..ny {
            for cx in 0..nx {
                let (x0, y0) = (cx * GRID_CELL, cy * GRID_CELL);
                let (x1, y1) = (x0 + GRID_CELL, y0 + GRID_CELL);
                for (id, r) in rects.iter().enumerate() {
                    // Gap between the two rectangles on each axis, in i64: ranges can be
                    // as long as the floor.
                    let gx = (r.0 - x1).max(x0 - r.2).max(0) as i64;
                    let gy = (r.1 - y1).max(y0 - r.3).max(0) as i64;
                    if gx * gx + gy * gy <= (range as i64) * (range as i64) {
                        ids.push(id as u32);
                    }
                }
                offsets.push(ids.len() as u32);
            }
        }
        SolidGrid { nx, ny, offsets, ids }
    }

    /// The solids that may be within range of the point (x, y).
    #[inline]
    pub fn near(&self, x: i32, y: i32) -> &[u32] {
        let cx = (x / GRID_CELL).clamp(0, self.nx - 1);
        let cy = (y / GRID_CELL).clamp(0, self.ny - 1);
        let c = (cy * self.nx + cx) as usize;
        &self.ids[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }
}
