//! The two stages of one's own that `swapping_a_stage.rs` checks and `benches/swapped_stage.rs`
//! times, written outside the crates that own the traits.

use firsthit_core::{Ray, glam::Vec3};
use firsthit_raster::{Hull, Projection, Raster};
use firsthit_traversal::{AmanatidesWoo, CellBox, CellSpan, Traversal};

/// The bounding rectangle of the hull's rows: every pixel the hull hands out, and more.
#[derive(Clone, Copy)]
pub struct Rectangle;
impl Raster for Rectangle {
    fn scan(&self, p: &Projection, lo: Vec3, hi: Vec3, row: &mut dyn FnMut(u32, u32, u32)) {
        let mut rows = Vec::new();
        Hull.scan(p, lo, hi, &mut |y, x0, x1| rows.push((y, x0, x1)));
        let (Some(x0), Some(x1)) = (
            rows.iter().map(|r| r.1).min(),
            rows.iter().map(|r| r.2).max(),
        ) else {
            return;
        };
        for &(y, _, _) in &rows {
            row(y, x0, x1);
        }
    }
}

/// A walk that loses the last cell of every box.
#[derive(Clone, Copy)]
pub struct StopsEarly;
impl Traversal for StopsEarly {
    type Walk = std::vec::IntoIter<CellSpan>;
    fn walk(&self, ray: Ray, cells: CellBox) -> Self::Walk {
        let mut v: Vec<_> = AmanatidesWoo.walk(ray, cells).collect();
        v.pop();
        v.into_iter()
    }
}
