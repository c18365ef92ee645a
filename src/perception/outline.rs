//! Outlines of an obstacle mask as polygons on the cell edges. Every vertex is a cell corner, so
//! rasterising the polygons at cell centres gives back exactly the mask: the capture's scene and
//! grid agree cell for cell.

use nalgebra::{Point2, Vector2};

use super::occupancy::{Occupancy, PerceptionParams, components};
use crate::geometry::Polygon;
use crate::grid::GridFrame;
use crate::scene::Obstacle;

/// One closed outline: counter-clockwise around an obstacle, clockwise around a free region the
/// obstacle encloses. Vertices are the corners where the outline turns.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    pub vertices: Vec<Point2<f64>>,
    /// The solid cell (row-major index) whose edge the outline starts on.
    pub cell: usize,
    pub encloses_free_space: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Heading {
    East,
    North,
    West,
    South,
}

impl Heading {
    const ALL: [Heading; 4] = [Heading::South, Heading::East, Heading::North, Heading::West];

    fn step(self) -> (i64, i64) {
        match self {
            Heading::East => (1, 0),
            Heading::North => (0, 1),
            Heading::West => (-1, 0),
            Heading::South => (0, -1),
        }
    }

    fn left(self) -> Heading {
        match self {
            Heading::East => Heading::North,
            Heading::North => Heading::West,
            Heading::West => Heading::South,
            Heading::South => Heading::East,
        }
    }

    fn right(self) -> Heading {
        self.left().left().left()
    }

    /// The cells ahead-left and ahead-right of corner `(vx, vy)` when walking this way.
    fn ahead(self, (vx, vy): (i64, i64)) -> [(i64, i64); 2] {
        match self {
            Heading::East => [(vx, vy), (vx, vy - 1)],
            Heading::North => [(vx - 1, vy), (vx, vy)],
            Heading::West => [(vx - 1, vy - 1), (vx - 1, vy)],
            Heading::South => [(vx, vy - 1), (vx - 1, vy - 1)],
        }
    }

    /// Which side of the cell on its left an edge walked this way is (an index for `walked`).
    fn side(self) -> usize {
        match self {
            Heading::South => 3,
            Heading::East => 0,
            Heading::North => 1,
            Heading::West => 2,
        }
    }
}

/// Traces every boundary of `solid` (walking with the obstacle on the left; at a saddle the
/// walk turns left, keeping 4-connected obstacles apart), in row-major order of the first cell.
pub fn outlines(frame: &GridFrame, solid: &[bool]) -> Vec<Outline> {
    let (nx, ny) = (frame.nx as i64, frame.ny as i64);
    let is_solid = |(i, j): (i64, i64)| i >= 0 && j >= 0 && i < nx && j < ny && solid[(j * nx + i) as usize];
    let mut walked = vec![false; solid.len() * 4];
    let mut found = Vec::new();
    for cell in (0..solid.len()).filter(|&c| solid[c]) {
        let (i, j) = ((cell as i64) % nx, (cell as i64) / nx);
        for heading in Heading::ALL {
            // The cell's side along `heading` (with the cell on the left) starts at this corner.
            let start = match heading {
                Heading::East => (i, j),
                Heading::North => (i + 1, j),
                Heading::West => (i + 1, j + 1),
                Heading::South => (i, j + 1),
            };
            let (di, dj) = heading.right().step();
            if walked[cell * 4 + heading.side()] || is_solid((i + di, j + dj)) {
                continue;
            }
            let vertices = walk(start, heading, &is_solid, &mut walked, nx);
            let corners: Vec<Point2<f64>> =
                vertices.iter().map(|&(vx, vy)| frame.origin + Vector2::new(vx as f64, vy as f64) * frame.resolution).collect();
            let twice_area: i64 = (0..vertices.len())
                .map(|k| {
                    let (a, b) = (vertices[k], vertices[(k + 1) % vertices.len()]);
                    a.0 * b.1 - b.0 * a.1
                })
                .sum();
            found.push(Outline { vertices: corners, cell, encloses_free_space: twice_area < 0 });
        }
    }
    found
}

/// Walks one boundary from `start` until it closes; returns its turning corners.
fn walk(start: (i64, i64), first: Heading, is_solid: &impl Fn((i64, i64)) -> bool, walked: &mut [bool], nx: i64) -> Vec<(i64, i64)> {
    let (mut corner, mut heading) = (start, first);
    let mut turns = Vec::new();
    loop {
        // The edge about to be walked has the ahead-left cell of its start on its left.
        let [(ci, cj), _] = heading.ahead(corner);
        walked[((cj * nx + ci) * 4) as usize + heading.side()] = true;
        let (di, dj) = heading.step();
        corner = (corner.0 + di, corner.1 + dj);
        let [left, right] = heading.ahead(corner);
        let next = if !is_solid(left) {
            heading.left()
        } else if !is_solid(right) {
            heading
        } else {
            heading.right()
        };
        if next != heading {
            turns.push(corner);
        }
        heading = next;
        if (corner, heading) == (start, first) {
            return turns;
        }
    }
}

/// The obstacles of a cleaned mask, one per 4-connected component, named in row-major order.
/// Fails on an enclosed free region too large to fill: footprints are polygons without holes.
pub fn obstacles(occupancy: &Occupancy, h_min: f64, params: &PerceptionParams) -> Result<Vec<Obstacle>, String> {
    let frame = occupancy.frame;
    let (labels, components_found) = components(frame.nx, frame.ny, &occupancy.solid, true);
    // Each cell's mean top, gathered by component in one pass.
    let bins = &occupancy.bins;
    let mut tops: Vec<Vec<f32>> = vec![Vec::new(); components_found.len()];
    for (c, &label) in labels.iter().enumerate() {
        if label != 0 && bins.high[c] > 0 {
            tops[label as usize - 1].push(bins.high_z_sum[c] / bins.high[c] as f32);
        }
    }
    let mut found = Vec::new();
    for outline in outlines(&frame, &occupancy.solid) {
        let polygon = Polygon::new(outline.vertices).map_err(|e| format!("an obstacle outline is not a polygon ({e}); this is a bug"))?;
        if outline.encloses_free_space {
            let c = polygon.centroid();
            return Err(format!(
                "an obstacle encloses {:.4} m² of free space around ({:.2}, {:.2}), more than [scene.perception] fill_holes_m2; \
                 raise fill_holes_m2 above it to fill it (neither drone nor wind can reach it)",
                polygon.area(),
                c.x,
                c.y
            ));
        }
        let component_tops = std::mem::take(&mut tops[labels[outline.cell] as usize - 1]);
        // The median of the cells' mean tops is robust to stray hits; an obstacle that passed the
        // height filter blocks, so a top within the margin below h_min is raised to just above it.
        let height = (median(component_tops) as f64).max(h_min + params.margin_m.max(1e-3));
        found.push(Obstacle { name: format!("obstacle{}", found.len() + 1), footprint: polygon, height });
    }
    Ok(found)
}

fn median(mut values: Vec<f32>) -> f32 {
    if values.is_empty() {
        return f32::NAN;
    }
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(nx: usize, ny: usize) -> GridFrame {
        GridFrame { nx, ny, resolution: 0.5, origin: Point2::new(1.0, 2.0) }
    }

    fn mask(rows: &[&str]) -> (GridFrame, Vec<bool>) {
        let f = frame(rows[0].len(), rows.len());
        (f, rows.iter().rev().flat_map(|r| r.chars().map(|c| c == '#')).collect())
    }

    /// Rasterising the outlines at cell centres must give the mask back.
    fn rasterised(frame: &GridFrame, polygons: &[Polygon]) -> Vec<bool> {
        (0..frame.cells()).map(|c| polygons.iter().any(|p| p.contains(frame.centre(c % frame.nx, c / frame.nx)))).collect()
    }

    #[test]
    fn a_rectangle_has_four_corners_counter_clockwise() {
        let (f, m) = mask(&["....", ".##.", ".##.", "...."]);
        let found = outlines(&f, &m);
        assert_eq!(found.len(), 1);
        let o = &found[0];
        assert!(!o.encloses_free_space);
        assert_eq!(o.cell, 5);
        let expected = [(1.5, 2.5), (2.5, 2.5), (2.5, 3.5), (1.5, 3.5)].map(|(x, y)| Point2::new(x, y));
        let start = o.vertices.iter().position(|v| *v == expected[0]).expect("the south-west corner is a vertex");
        let rotated: Vec<_> = o.vertices[start..].iter().chain(&o.vertices[..start]).copied().collect();
        assert_eq!(rotated, expected);
    }

    #[test]
    fn shapes_round_trip_through_polygons_and_the_rasteriser() {
        let (f, m) = mask(&["##......##", "#..####..#", "...#..#...", "...####...", "#........#", "###....###"]);
        let found = outlines(&f, &m);
        let holes: Vec<_> = found.iter().filter(|o| o.encloses_free_space).collect();
        assert_eq!(holes.len(), 1, "the ring encloses one free region");
        let polygons: Vec<Polygon> = found.iter().filter(|o| !o.encloses_free_space).map(|o| Polygon::new(o.vertices.clone()).unwrap()).collect();
        assert_eq!(polygons.len(), 5);
        let mut filled = m.clone();
        // The ring's two enclosed cells are inside its outer outline.
        filled[3 * 10 + 4] = true;
        filled[3 * 10 + 5] = true;
        assert_eq!(rasterised(&f, &polygons), filled);
    }

    #[test]
    fn obstacles_touching_the_arena_edge_are_closed_along_it() {
        let (f, m) = mask(&["###", "###", "###"]);
        let found = outlines(&f, &m);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].vertices.len(), 4);
        assert_eq!(Polygon::new(found[0].vertices.clone()).unwrap().area(), 2.25);
    }
}
