//! Planar geometry for obstacle footprints: the exact cell-centre rasteriser and the
//! scene checks both rest on the same half-open crossing rule, so a point is "inside" a
//! footprint for validation exactly when the grid marks its cell solid.

use nalgebra::{Point2, Rotation2, Vector2};
use serde::{Deserialize, Serialize};

/// A simple polygon, vertices counter-clockwise, not closed (last != first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    vertices: Vec<Point2<f64>>,
}

/// Why a vertex list is not a usable footprint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("a polygon needs at least 3 vertices, this one has {0}")]
    TooFewVertices(usize),
    #[error("the polygon has zero area (its vertices are collinear or repeated)")]
    ZeroArea,
    #[error("the polygon's edges {0} and {1} cross each other; give the vertices in boundary order")]
    SelfIntersecting(usize, usize),
}

impl Polygon {
    /// Builds a polygon from vertices in either orientation; it is stored counter-clockwise.
    pub fn new(mut vertices: Vec<Point2<f64>>) -> Result<Self, PolygonError> {
        if vertices.len() > 1 && vertices.first() == vertices.last() {
            vertices.pop();
        }
        if vertices.len() < 3 {
            return Err(PolygonError::TooFewVertices(vertices.len()));
        }
        let polygon = Polygon { vertices };
        // Crossings first: a bow-tie's lobes cancel, and "zero area" would mislead.
        if let Some((a, b)) = polygon.first_crossing() {
            return Err(PolygonError::SelfIntersecting(a, b));
        }
        let area = polygon.signed_area();
        if area.abs() <= f64::EPSILON * polygon.bounding_box_area().max(f64::MIN_POSITIVE) {
            return Err(PolygonError::ZeroArea);
        }
        let mut polygon = polygon;
        if area < 0.0 {
            polygon.vertices.reverse();
        }
        Ok(polygon)
    }

    /// The footprint of a box of `size` centred at `centre`, rotated by `yaw` radians.
    pub fn rotated_rectangle(centre: Point2<f64>, size: Vector2<f64>, yaw: f64) -> Result<Self, PolygonError> {
        let rotation = Rotation2::new(yaw);
        let half = size / 2.0;
        let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy)| centre + rotation * Vector2::new(sx * half.x, sy * half.y));
        Polygon::new(corners.to_vec())
    }

    pub fn vertices(&self) -> &[Point2<f64>] {
        &self.vertices
    }

    /// Edges as (start, end) pairs, closing the ring.
    pub fn edges(&self) -> impl Iterator<Item = (Point2<f64>, Point2<f64>)> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |k| (self.vertices[k], self.vertices[(k + 1) % n]))
    }

    /// Shoelace area, positive for counter-clockwise order.
    pub fn signed_area(&self) -> f64 {
        self.edges().map(|(a, b)| a.x * b.y - b.x * a.y).sum::<f64>() / 2.0
    }

    pub fn area(&self) -> f64 {
        self.signed_area().abs()
    }

    pub fn centroid(&self) -> Point2<f64> {
        let (mut cx, mut cy) = (0.0, 0.0);
        for (a, b) in self.edges() {
            let cross = a.x * b.y - b.x * a.y;
            cx += (a.x + b.x) * cross;
            cy += (a.y + b.y) * cross;
        }
        let six_area = 6.0 * self.signed_area();
        Point2::new(cx / six_area, cy / six_area)
    }

    /// (min, max) corners of the axis-aligned bounding box.
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let mut lo = self.vertices[0];
        let mut hi = self.vertices[0];
        for v in &self.vertices {
            lo = Point2::new(lo.x.min(v.x), lo.y.min(v.y));
            hi = Point2::new(hi.x.max(v.x), hi.y.max(v.y));
        }
        (lo, hi)
    }

    fn bounding_box_area(&self) -> f64 {
        let (lo, hi) = self.bounds();
        (hi.x - lo.x) * (hi.y - lo.y)
    }

    /// Even-odd containment under the half-open rule of [`Polygon::row_crossings`]: inside
    /// means the point falls in a `[x_enter, x_leave)` interval of its row.
    pub fn contains(&self, p: Point2<f64>) -> bool {
        let mut crossings = Vec::new();
        self.row_crossings(p.y, &mut crossings);
        crossings.sort_by(f64::total_cmp);
        crossings.chunks_exact(2).any(|pair| pair[0] <= p.x && p.x < pair[1])
    }

    /// Appends the x coordinates where the horizontal line at `y` crosses the boundary.
    /// An edge counts when `y` lies in `[min(y0, y1), max(y0, y1))`, so vertices on the line
    /// are counted once and horizontal edges never, which keeps the count even.
    pub fn row_crossings(&self, y: f64, out: &mut Vec<f64>) {
        for (a, b) in self.edges() {
            if (a.y <= y) != (b.y <= y) {
                out.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
            }
        }
    }

    /// Distance from `p` to the boundary, negative inside: the clearance a point has from
    /// this footprint.
    pub fn signed_distance(&self, p: Point2<f64>) -> f64 {
        let d = self.edges().map(|(a, b)| segment_distance(a, b, p)).fold(f64::INFINITY, f64::min);
        if self.contains(p) { -d } else { d }
    }

    /// Shortest distance between two footprints, 0 where they touch or overlap: the width of
    /// the gap between them.
    pub fn distance(&self, other: &Polygon) -> f64 {
        let overlap = self.edges().any(|e| other.edges().any(|f| segments_intersect(e, f)))
            || self.contains(other.vertices[0])
            || other.contains(self.vertices[0]);
        if overlap {
            return 0.0;
        }
        // Disjoint polygons: the nearest pair always includes a vertex of one of them.
        let one_way = |a: &Polygon, b: &Polygon| {
            a.vertices.iter().flat_map(|&v| b.edges().map(move |(p, q)| segment_distance(p, q, v))).fold(f64::INFINITY, f64::min)
        };
        one_way(self, other).min(one_way(other, self))
    }

    /// First pair of non-adjacent edges that intersect, if any (O(n²); footprints are small).
    fn first_crossing(&self) -> Option<(usize, usize)> {
        let n = self.vertices.len();
        let edges: Vec<_> = self.edges().collect();
        for i in 0..n {
            for j in i + 1..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                if !adjacent && segments_intersect(edges[i], edges[j]) {
                    return Some((i, j));
                }
            }
        }
        None
    }
}

/// Distance from `p` to the closed segment `ab`.
pub fn segment_distance(a: Point2<f64>, b: Point2<f64>, p: Point2<f64>) -> f64 {
    (closest_on_segment(a, b, p) - p).norm()
}

/// The point of the closed segment `ab` nearest to `p`.
pub fn closest_on_segment(a: Point2<f64>, b: Point2<f64>, p: Point2<f64>) -> Point2<f64> {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    a + ab * s
}

fn orientation(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>) -> f64 {
    (b - a).perp(&(c - a))
}

fn on_segment(a: Point2<f64>, b: Point2<f64>, p: Point2<f64>) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Closed-segment intersection test, touching included.
fn segments_intersect((a, b): (Point2<f64>, Point2<f64>), (c, d): (Point2<f64>, Point2<f64>)) -> bool {
    let (d1, d2) = (orientation(c, d, a), orientation(c, d, b));
    let (d3, d4) = (orientation(a, b, c), orientation(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2<f64> {
        Point2::new(x, y)
    }

    #[test]
    fn clockwise_input_is_stored_counter_clockwise() {
        let square = Polygon::new(vec![p(0.0, 0.0), p(0.0, 1.0), p(1.0, 1.0), p(1.0, 0.0)]).unwrap();
        assert_eq!(square.signed_area(), 1.0);
        assert_eq!(square.centroid(), p(0.5, 0.5));
    }

    #[test]
    fn degenerate_polygons_are_rejected() {
        assert_eq!(Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0)]), Err(PolygonError::TooFewVertices(2)));
        assert_eq!(Polygon::new(vec![p(0.0, 0.0), p(1.0, 1.0), p(2.0, 2.0)]), Err(PolygonError::ZeroArea));
        let bowtie = Polygon::new(vec![p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0), p(0.0, 1.0)]);
        assert!(matches!(bowtie, Err(PolygonError::SelfIntersecting(_, _))));
    }

    #[test]
    fn rotated_rectangle_keeps_its_area_and_centre() {
        let r = Polygon::rotated_rectangle(p(1.5, 0.9), Vector2::new(1.0, 0.4), 0.7).unwrap();
        assert!((r.area() - 0.4).abs() < 1e-12);
        assert!((r.centroid() - p(1.5, 0.9)).norm() < 1e-12);
        // A quarter turn swaps the extents.
        let (lo, hi) = Polygon::rotated_rectangle(p(0.0, 0.0), Vector2::new(1.0, 0.4), std::f64::consts::FRAC_PI_2).unwrap().bounds();
        assert!((hi.x - lo.x - 0.4).abs() < 1e-12 && (hi.y - lo.y - 1.0).abs() < 1e-12);
    }

    #[test]
    fn signed_distance_is_negative_inside() {
        let square = Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]).unwrap();
        assert!((square.signed_distance(p(0.5, 0.25)) + 0.25).abs() < 1e-12);
        assert!((square.signed_distance(p(2.0, 0.5)) - 1.0).abs() < 1e-12);
        assert!((square.signed_distance(p(4.0, 5.0)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn containment_is_half_open() {
        let square = Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]).unwrap();
        assert!(square.contains(p(0.0, 0.0)));
        assert!(square.contains(p(0.5, 0.999)));
        assert!(!square.contains(p(1.0, 0.5)));
        assert!(!square.contains(p(0.5, 1.0)));
        // A non-convex L shape: the notch is outside.
        let l = Polygon::new(vec![p(0.0, 0.0), p(2.0, 0.0), p(2.0, 1.0), p(1.0, 1.0), p(1.0, 2.0), p(0.0, 2.0)]).unwrap();
        assert!(l.contains(p(0.5, 1.5)) && l.contains(p(1.5, 0.5)));
        assert!(!l.contains(p(1.5, 1.5)));
        assert_eq!(l.area(), 3.0);
    }

    #[test]
    fn distance_between_footprints_is_the_gap() {
        let square = |x: f64, y: f64| Polygon::new(vec![p(x, y), p(x + 1.0, y), p(x + 1.0, y + 1.0), p(x, y + 1.0)]).unwrap();
        // Side by side 0.5 apart; corner to corner (3, 4, 5); touching; overlapping.
        assert!((square(0.0, 0.0).distance(&square(1.5, 0.2)) - 0.5).abs() < 1e-12);
        assert!((square(0.0, 0.0).distance(&square(4.0, 5.0)) - 5.0).abs() < 1e-12);
        assert_eq!(square(0.0, 0.0).distance(&square(1.0, 0.5)), 0.0);
        assert_eq!(square(0.0, 0.0).distance(&square(0.5, 0.5)), 0.0);
        // One inside the other: no edge crosses, still no gap.
        let big = Polygon::new(vec![p(-1.0, -1.0), p(3.0, -1.0), p(3.0, 3.0), p(-1.0, 3.0)]).unwrap();
        assert_eq!(big.distance(&square(0.0, 0.0)), 0.0);
        // A box turned 45°, its corner 0.3 m from a square's side.
        let diamond = Polygon::rotated_rectangle(p(1.3 + 0.5 * 2f64.sqrt(), 0.5), Vector2::new(1.0, 1.0), std::f64::consts::FRAC_PI_4).unwrap();
        assert!((square(0.0, 0.0).distance(&diamond) - 0.3).abs() < 1e-12);
    }
}
