//! Pixel-space geometry shared by entries: crop boxes and camera intrinsics.

use serde::{Deserialize, Serialize};

/// Axis-aligned crop in full-frame pixels; `x1`/`y1` are exclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CropBox {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl CropBox {
    /// Zero when the box is inverted, so callers need not special-case it.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    pub fn is_empty(&self) -> bool {
        self.width() == 0 || self.height() == 0
    }

    /// Whether a (sub-pixel) frame point lies inside `[x0,x1) × [y0,y1)`.
    pub fn contains(&self, px: [f32; 2]) -> bool {
        let [x, y] = px.map(f64::from);
        x >= f64::from(self.x0) && x < f64::from(self.x1) && y >= f64::from(self.y0) && y < f64::from(self.y1)
    }

    pub fn to_array(&self) -> [u32; 4] {
        [self.x0, self.y0, self.x1, self.y1]
    }

    pub fn from_array([x0, y0, x1, y1]: [u32; 4]) -> Self {
        CropBox { x0, y0, x1, y1 }
    }
}

/// Pinhole camera intrinsics, all in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    pub fn is_finite(&self) -> bool {
        [self.fx, self.fy, self.cx, self.cy].iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_box_size_and_contains() {
        let b = CropBox { x0: 10, y0: 20, x1: 30, y1: 25 };
        assert_eq!((b.width(), b.height()), (20, 5));
        assert!(b.contains([10.0, 20.0]));
        assert!(b.contains([29.9, 24.9]));
        assert!(!b.contains([30.0, 22.0]), "x1 is exclusive");
        assert!(!b.contains([15.0, 25.0]), "y1 is exclusive");
        assert!(!b.contains([9.99, 22.0]));
        assert!(!b.contains([f32::NAN, 22.0]));
        assert_eq!(CropBox::from_array(b.to_array()), b);
    }

    #[test]
    fn inverted_box_is_empty() {
        let b = CropBox { x0: 5, y0: 5, x1: 4, y1: 9 };
        assert_eq!(b.width(), 0);
        assert!(b.is_empty());
        assert!(!b.contains([4.5, 6.0]));
    }

    #[test]
    fn intrinsics_finite() {
        let mut k = Intrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0, width: 640, height: 480 };
        assert!(k.is_finite());
        k.cy = f64::INFINITY;
        assert!(!k.is_finite());
    }
}
