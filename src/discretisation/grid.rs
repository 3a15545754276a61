//! The uniform staggered grid on [0, H] in natural units.

/// N cells of width dz = 1/N \[H\]; cell k spans faces k and k+1, face 0 is the bottom wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Number of cells N.
    pub cells: usize,
    /// Cell width dz = 1/N \[H\].
    pub dz: f64,
}

impl Grid {
    /// A grid of `cells` cells over the unit height.
    pub fn new(cells: usize) -> Self {
        Self {
            cells,
            dz: 1.0 / cells as f64,
        }
    }

    /// Height of the centre of cell k \[H\].
    #[inline]
    pub fn centre(&self, k: usize) -> f64 {
        (k as f64 + 0.5) * self.dz
    }

    /// Height of face i \[H\] (face 0 bottom wall, face N top wall).
    #[inline]
    pub fn face(&self, i: usize) -> f64 {
        i as f64 * self.dz
    }

    /// Number of faces N + 1.
    #[inline]
    pub fn faces(&self) -> usize {
        self.cells + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_lie_midway_between_faces() {
        let g = Grid::new(20);
        assert_eq!(g.faces(), 21);
        assert!((g.face(20) - 1.0).abs() < 1e-15);
        for k in 0..20 {
            assert!((g.centre(k) - 0.5 * (g.face(k) + g.face(k + 1))).abs() < 1e-15);
        }
    }
}
