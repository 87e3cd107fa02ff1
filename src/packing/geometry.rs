//! Plane geometry for support checks: rectangles on the grid, convex hulls, point-in-polygon,
//! centroids, on nalgebra's points and vectors (integer points for the hull, so its orientation
//! tests are exact; f64 for centres of mass).

use nalgebra::{Point2, Vector2};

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

    pub fn centre(&self) -> Point2<f64> {
        Point2::new(
            (self.x0 + self.x1) as f64 / 2.0,
            (self.y0 + self.y1) as f64 / 2.0,
        )
    }

    pub fn corners(&self) -> [Point2<i32>; 4] {
        [
            Point2::new(self.x0, self.y0),
            Point2::new(self.x1, self.y0),
            Point2::new(self.x1, self.y1),
            Point2::new(self.x0, self.y1),
        ]
    }
}

/// Whether `o → a → b` turns left (> 0), right (< 0) or goes straight (0): the 2-D cross product,
/// in i64 so grid coordinates cannot overflow it.
fn turn(o: &Point2<i32>, a: &Point2<i32>, b: &Point2<i32>) -> i64 {
    let wide = |v: nalgebra::Vector2<i32>| v.map(|x| x as i64);
    wide(a - o).perp(&wide(b - o))
}

/// Convex hull of integer points, counter-clockwise, without collinear points (Andrew's monotone
/// chain). `points` is sorted and deduplicated in place.
pub fn convex_hull(points: &mut Vec<Point2<i32>>) -> Vec<Point2<i32>> {
    let mut hull = Vec::with_capacity(points.len() + 1);
    convex_hull_into(points, &mut hull);
    hull
}

/// [`convex_hull`] into a reusable buffer.
pub fn convex_hull_into(points: &mut Vec<Point2<i32>>, hull: &mut Vec<Point2<i32>>) {
    points.sort_unstable_by_key(|p| (p.x, p.y));
    points.dedup();
    hull.clear();
    if points.len() < 3 {
        hull.extend_from_slice(points);
        return;
    }
    let push = |hull: &mut Vec<Point2<i32>>, start: usize, pt: &Point2<i32>| {
        while hull.len() >= start + 2 && turn(&hull[hull.len() - 2], &hull[hull.len() - 1], pt) <= 0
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

/// Whether `q` lies inside or on the boundary of the convex, counter-clockwise polygon `points`
/// (never for fewer than 3 points).
pub fn convex_contains(points: &[Point2<f64>], q: &Point2<f64>) -> bool {
    const EPS: f64 = 1e-9;
    let n = points.len();
    n >= 3
        && (0..n).all(|i| {
            let (a, b) = (&points[i], &points[(i + 1) % n]);
            (b - a).perp(&(q - a)) >= -EPS
        })
}

/// A convex polygon in f64, counter-clockwise.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polygon {
    pub points: Vec<Point2<f64>>,
}

impl Polygon {
    /// The area centroid of the polygon (the vertex mean for degenerate ones).
    pub fn centroid(&self) -> Point2<f64> {
        let n = self.points.len();
        let mut a2 = 0.0;
        let mut c = Vector2::zeros();
        for i in 0..n {
            let (p, q) = (&self.points[i], &self.points[(i + 1) % n]);
            let w = p.coords.perp(&q.coords);
            a2 += w;
            c += (p.coords + q.coords) * w;
        }
        if a2.abs() < 1e-12 {
            let sum: Vector2<f64> = self.points.iter().map(|p| p.coords).sum();
            return Point2::from(sum / n.max(1) as f64);
        }
        Point2::from(c / (3.0 * a2))
    }

    /// The polygon scaled by `factor` about its centroid (0.9 shrinks it by 10%).
    pub fn scaled(&self, factor: f64) -> Polygon {
        let c = self.centroid();
        Polygon {
            points: self.points.iter().map(|p| c + (p - c) * factor).collect(),
        }
    }

    /// Whether `q` lies inside or on the boundary of this convex, counter-clockwise polygon.
    pub fn contains(&self, q: Point2<f64>) -> bool {
        convex_contains(&self.points, &q)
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
    points: Vec<Point2<i32>>,
    hull: Vec<Point2<i32>>,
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
        .extend(scratch.hull.iter().map(|p| p.map(|v| v as f64)));
    let c = out.centroid();
    let f = 1.0 - shrink;
    for p in out.points.iter_mut() {
        *p = c + (*p - c) * f;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[[i32; 2]]) -> Vec<Point2<i32>> {
        v.iter().map(|p| Point2::new(p[0], p[1])).collect()
    }

    #[test]
    fn hull_of_square_with_inner_points() {
        let mut p = pts(&[[0, 0], [2, 0], [2, 2], [0, 2], [1, 1], [1, 0]]);
        let h = convex_hull(&mut p);
        assert_eq!(h, pts(&[[0, 0], [2, 0], [2, 2], [0, 2]]));
    }

    #[test]
    fn shrunk_polygon_contains_centre_not_corner() {
        let p = support_polygon(&[Rect::new(0, 0, 10, 10)], 0.1);
        assert!(p.contains(Point2::new(5.0, 5.0)));
        assert!(p.contains(Point2::new(0.5, 0.5)));
        assert!(!p.contains(Point2::new(0.4, 5.0)));
        let c = p.centroid();
        assert!((c.x - 5.0).abs() < 1e-9 && (c.y - 5.0).abs() < 1e-9);
    }

    #[test]
    fn hull_spans_two_patches() {
        let p = support_polygon(&[Rect::new(0, 0, 2, 10), Rect::new(8, 0, 10, 10)], 0.1);
        assert!(p.contains(Point2::new(5.0, 5.0)));
    }

    #[test]
    fn the_centroid_of_an_l_shape_is_its_area_centroid() {
        // Not convex, but the area formula holds for any simple polygon: two unit squares side
        // by side and one on top of the left one.
        let l = Polygon {
            points: [
                [0.0, 0.0],
                [2.0, 0.0],
                [2.0, 1.0],
                [1.0, 1.0],
                [1.0, 2.0],
                [0.0, 2.0],
            ]
            .iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect(),
        };
        let c = l.centroid();
        assert!(
            (c.x - 5.0 / 6.0).abs() < 1e-12 && (c.y - 5.0 / 6.0).abs() < 1e-12,
            "{c}"
        );
        assert!(
            !convex_contains(&l.points[..2], &c),
            "fewer than 3 points contain nothing"
        );
    }
}
