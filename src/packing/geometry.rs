//! Plane geometry for support checks: rectangles on the grid, convex hulls, point-in-polygon.

/// A half-open rectangle `[x0, x1) × [y0, y1)` on the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x0: i32, y0: i32, x1: i32, y1: i32) -> Self {
        Rect { x0, y0, x1, y1 }
    }

    pub fn area(&self) -> i64 {
        if self.is_empty() {
            0
        } else {
            (self.x1 - self.x0) as i64 * (self.y1 - self.y0) as i64
        }
    }

    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }

    /// The overlap of two rectangles (possibly empty).
    pub fn intersect(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }

    pub fn contains_rect(&self, o: &Rect) -> bool {
        o.x0 >= self.x0 && o.y0 >= self.y0 && o.x1 <= self.x1 && o.y1 <= self.y1
    }

    pub fn centre(&self) -> [f64; 2] {
        [
            (self.x0 + self.x1) as f64 / 2.0,
            (self.y0 + self.y1) as f64 / 2.0,
        ]
    }

    pub fn corners(&self) -> [[i32; 2]; 4] {
        [
            [self.x0, self.y0],
            [self.x1, self.y0],
            [self.x1, self.y1],
            [self.x0, self.y1],
        ]
    }
}

fn cross(o: [i64; 2], a: [i64; 2], b: [i64; 2]) -> i64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull of integer points, counter-clockwise, without collinear points (Andrew's monotone
/// chain). `points` is sorted and deduplicated in place.
pub fn convex_hull(points: &mut Vec<[i32; 2]>) -> Vec<[i32; 2]> {
    let mut hull = Vec::with_capacity(points.len() + 1);
    convex_hull_into(points, &mut hull);
    hull
}

/// [`convex_hull`] into a reusable buffer.
pub fn convex_hull_into(points: &mut Vec<[i32; 2]>, hull: &mut Vec<[i32; 2]>) {
    points.sort_unstable();
    points.dedup();
    hull.clear();
    if points.len() < 3 {
        hull.extend_from_slice(points);
        return;
    }
    let p = |i: &[i32; 2]| [i[0] as i64, i[1] as i64];
    let push = |hull: &mut Vec<[i32; 2]>, start: usize, pt: &[i32; 2]| {
        while hull.len() >= start + 2
            && cross(p(&hull[hull.len() - 2]), p(&hull[hull.len() - 1]), p(pt)) <= 0
        {
            hull.pop();
        }
        hull.push(*pt);
    };
    for pt in points.iter() {
        push(hull, 0, pt);
    }
    hull.pop();
    let start = hull.len();
    for pt in points.iter().rev() {
        push(hull, start, pt);
    }
    hull.pop();
}

/// A convex polygon in f64, counter-clockwise.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polygon {
    pub points: Vec<[f64; 2]>,
}

impl Polygon {
    /// The area centroid of the polygon (the vertex mean for degenerate ones).
    pub fn centroid(&self) -> [f64; 2] {
        let n = self.points.len();
        let mut a2 = 0.0;
        let (mut cx, mut cy) = (0.0, 0.0);
        for i in 0..n {
            let [x0, y0] = self.points[i];
            let [x1, y1] = self.points[(i + 1) % n];
            let c = x0 * y1 - x1 * y0;
            a2 += c;
            cx += (x0 + x1) * c;
            cy += (y0 + y1) * c;
        }
        if a2.abs() < 1e-12 {
            let m = n.max(1) as f64;
            let sx: f64 = self.points.iter().map(|p| p[0]).sum();
            let sy: f64 = self.points.iter().map(|p| p[1]).sum();
            return [sx / m, sy / m];
        }
        [cx / (3.0 * a2), cy / (3.0 * a2)]
    }

    /// The polygon scaled by `factor` about its centroid (0.9 shrinks it by 10%).
    pub fn scaled(&self, factor: f64) -> Polygon {
        let c = self.centroid();
        Polygon {
            points: self
                .points
                .iter()
                .map(|p| [c[0] + factor * (p[0] - c[0]), c[1] + factor * (p[1] - c[1])])
                .collect(),
        }
    }

    /// Whether `q` lies inside or on the boundary of this convex, counter-clockwise polygon.
    pub fn contains(&self, q: [f64; 2]) -> bool {
        let n = self.points.len();
        if n < 3 {
            return false;
        }
        const EPS: f64 = 1e-9;
        (0..n).all(|i| {
            let a = self.points[i];
            let b = self.points[(i + 1) % n];
            (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= -EPS
        })
    }
}

/// The convex hull of a set of rectangles, shrunk by `shrink` (0.1 = 10%) towards its centroid.
pub fn support_polygon(patches: &[Rect], shrink: f64) -> Polygon {
    let mut out = Polygon::default();
    support_polygon_into(
        patches.iter().copied(),
        shrink,
        &mut HullScratch::default(),
        &mut out,
    );
    out
}

/// Buffers for [`support_polygon_into`].
#[derive(Clone, Debug, Default)]
pub struct HullScratch {
    points: Vec<[i32; 2]>,
    hull: Vec<[i32; 2]>,
}

/// [`support_polygon`] into reusable buffers.
pub fn support_polygon_into(
    patches: impl Iterator<Item = Rect>,
    shrink: f64,
    scratch: &mut HullScratch,
    out: &mut Polygon,
) {
    scratch.points.clear();
    for r in patches {
        scratch.points.extend_from_slice(&r.corners());
    }
    convex_hull_into(&mut scratch.points, &mut scratch.hull);
    out.points.clear();
    out.points
        .extend(scratch.hull.iter().map(|p| [p[0] as f64, p[1] as f64]));
    let c = out.centroid();
    let f = 1.0 - shrink;
    for p in out.points.iter_mut() {
        *p = [c[0] + f * (p[0] - c[0]), c[1] + f * (p[1] - c[1])];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_inner_points() {
        let mut pts = vec![[0, 0], [2, 0], [2, 2], [0, 2], [1, 1], [1, 0]];
        let h = convex_hull(&mut pts);
        assert_eq!(h, vec![[0, 0], [2, 0], [2, 2], [0, 2]]);
    }

    #[test]
    fn shrunk_polygon_contains_centre_not_corner() {
        let p = support_polygon(&[Rect::new(0, 0, 10, 10)], 0.1);
        assert!(p.contains([5.0, 5.0]));
        assert!(p.contains([0.5, 0.5]));
        assert!(!p.contains([0.4, 5.0]));
        let c = p.centroid();
        assert!((c[0] - 5.0).abs() < 1e-9 && (c[1] - 5.0).abs() < 1e-9);
    }

    #[test]
    fn hull_spans_two_patches() {
        let p = support_polygon(&[Rect::new(0, 0, 2, 10), Rect::new(8, 0, 10, 10)], 0.1);
        assert!(p.contains([5.0, 5.0]));
    }
}
