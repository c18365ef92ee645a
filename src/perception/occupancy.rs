//! Bird's-eye occupancy from world points: bin every point into the cell below it, call a cell
//! an obstacle where enough of its points stand in the height band of the flight altitude, then
//! clean the mask the way a capture's artefacts demand (speckle, ragged edges, dropout holes).

use serde::{Deserialize, Serialize};

use super::PointCloud;
use crate::distance::distance_transform;
use crate::grid::GridFrame;

/// How a capture becomes an occupancy grid. Lengths in metres, areas in m².
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionParams {
    /// A point is an obstacle hit above `h_min − margin_m`: obstacles just below the flight
    /// altitude still block a drone that has height and altitude error.
    pub margin_m: f64,
    /// Points above this height (lamps, the camera rig, the ceiling) are ignored.
    pub ceiling_m: f64,
    /// Obstacle hits a cell needs...
    pub min_points: u32,
    /// ...and the share of its points they must be: an edge cell that caught a few noisy top
    /// points but mostly sees floor stays free.
    pub obstacle_fraction: f64,
    /// Opening (erosion then dilation) by a disc of this radius removes spurs and flying pixels.
    pub open_radius_m: f64,
    /// Closing (dilation then erosion) by a disc of this radius fills dropouts in obstacle tops.
    pub close_radius_m: f64,
    /// Obstacle components smaller than this are noise.
    pub min_component_m2: f64,
    /// Free regions enclosed by an obstacle and at most this large are filled (dropouts); the
    /// drone and the wind cannot reach them anyway.
    pub fill_holes_m2: f64,
    /// A capture with fewer valid (finite) points than this share is refused as broken.
    pub min_valid_fraction: f64,
    /// Depth images: pixels whose depth jumps by more than this from a neighbour's are dropped
    /// as flying pixels (see `depth::drop_depth_edges`).
    pub depth_edge_m: f64,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        PerceptionParams {
            margin_m: 0.03,
            ceiling_m: 1.0,
            min_points: 1,
            obstacle_fraction: 0.5,
            open_radius_m: 0.015,
            close_radius_m: 0.02,
            min_component_m2: 0.0025,
            fill_holes_m2: 0.01,
            min_valid_fraction: 0.5,
            depth_edge_m: 0.05,
        }
    }
}

impl PerceptionParams {
    pub fn validate(&self, h_min: f64) -> Result<(), String> {
        crate::checks::non_negative(&[
            ("margin_m", self.margin_m),
            ("open_radius_m", self.open_radius_m),
            ("close_radius_m", self.close_radius_m),
            ("min_component_m2", self.min_component_m2),
            ("fill_holes_m2", self.fill_holes_m2),
        ])?;
        if self.margin_m >= h_min {
            return Err(format!(
                "margin_m = {} must be below the flight altitude h_min = {h_min} m, or the floor counts as an obstacle",
                self.margin_m
            ));
        }
        if !(self.ceiling_m.is_finite() && self.ceiling_m > h_min) {
            return Err(format!("ceiling_m = {} must be above the flight altitude h_min = {h_min} m", self.ceiling_m));
        }
        if !(self.depth_edge_m.is_finite() && self.depth_edge_m > 0.0) {
            return Err(format!("depth_edge_m = {} must be a positive jump in metres", self.depth_edge_m));
        }
        if self.min_points == 0 {
            return Err("min_points must be at least 1, or every cell without points is an obstacle".into());
        }
        for (name, v) in [("obstacle_fraction", self.obstacle_fraction), ("min_valid_fraction", self.min_valid_fraction)] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(format!("{name} = {v} must be a share in (0, 1]"));
            }
        }
        Ok(())
    }
}

/// Where a capture's points went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointCounts {
    pub total: usize,
    /// NaN or infinite coordinates (and, for depth images, pixels without a measurement).
    pub invalid: usize,
    /// Outside the arena's footprint.
    pub outside: usize,
    pub above_ceiling: usize,
    /// In the height band: obstacle hits.
    pub high: usize,
    /// Below the band: floor and low obstacles.
    pub low: usize,
}

/// Per-cell tallies of a capture's points.
#[derive(Debug, Clone, PartialEq)]
pub struct Bins {
    pub high: Vec<u32>,
    pub low: Vec<u32>,
    /// Sum of the obstacle hits' heights per cell: their mean is the cell's top, unbiased by
    /// noise (a maximum would read high by about two σ).
    pub high_z_sum: Vec<f32>,
    pub counts: PointCounts,
}

/// Bins `cloud` onto `frame`: points with `band.0 < z ≤ band.1` are obstacle hits, lower ones
/// floor. Integer tallies and maxima do not depend on the order of the points.
pub fn bin_points(cloud: &PointCloud, frame: &GridFrame, band: (f32, f32)) -> Bins {
    let cells = frame.cells();
    let mut bins = Bins {
        high: vec![0; cells],
        low: vec![0; cells],
        high_z_sum: vec![0.0; cells],
        counts: PointCounts { total: cloud.len(), ..PointCounts::default() },
    };
    let inv = (1.0 / frame.resolution) as f32;
    let (ox, oy) = (frame.origin.x as f32, frame.origin.y as f32);
    let (nx, ny) = (frame.nx as f32, frame.ny as f32);
    for ((&x, &y), &z) in cloud.x.iter().zip(&cloud.y).zip(&cloud.z) {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            bins.counts.invalid += 1;
            continue;
        }
        let (fx, fy) = ((x - ox) * inv, (y - oy) * inv);
        if !(fx >= 0.0 && fy >= 0.0 && fx < nx && fy < ny) {
            bins.counts.outside += 1;
            continue;
        }
        let cell = fy as usize * frame.nx + fx as usize;
        if z > band.1 {
            bins.counts.above_ceiling += 1;
        } else if z > band.0 {
            bins.counts.high += 1;
            bins.high[cell] += 1;
            bins.high_z_sum[cell] += z;
        } else {
            bins.counts.low += 1;
            bins.low[cell] += 1;
        }
    }
    bins
}

/// What each cleaning step did, for the log and the capture's summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cleaning {
    pub classified: usize,
    pub closed: usize,
    pub opened: usize,
    pub speckle_removed: usize,
    pub saddles_bridged: usize,
    pub holes_filled: usize,
}

/// The obstacle mask of a capture, row-major on its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Occupancy {
    pub frame: GridFrame,
    pub solid: Vec<bool>,
    pub bins: Bins,
    /// Solid cells after each step.
    pub cleaning: Cleaning,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    #[error("the capture has no points")]
    Empty,
    #[error(
        "only {valid} of the capture's {total} points or pixels are valid (finite, measured); below min_valid_fraction = {min_fraction}: the capture looks broken"
    )]
    MostlyInvalid { valid: usize, total: usize, min_fraction: f64 },
    #[error(
        "none of the capture's {valid} valid points lies over the {width} m × {depth} m arena; points must be in the world frame, in metres, with the arena's corner at the origin"
    )]
    NothingOverArena { valid: usize, width: f64, depth: f64 },
}

/// The obstacle mask at flight altitude `h_min` from `cloud`, cleaned as `params` say.
/// `unmeasured` counts what the sensor saw nothing at (a depth image's blank pixels), so a
/// mostly blank image is refused like a mostly-NaN cloud.
pub fn occupancy(
    cloud: &PointCloud,
    unmeasured: usize,
    frame: GridFrame,
    h_min: f64,
    params: &PerceptionParams,
) -> Result<Occupancy, PerceptionError> {
    let mut bins = bin_points(cloud, &frame, ((h_min - params.margin_m) as f32, params.ceiling_m as f32));
    bins.counts.total += unmeasured;
    bins.counts.invalid += unmeasured;
    let counts = bins.counts;
    if counts.total == 0 {
        return Err(PerceptionError::Empty);
    }
    let valid = counts.total - counts.invalid;
    if (valid as f64) < params.min_valid_fraction * counts.total as f64 {
        return Err(PerceptionError::MostlyInvalid { valid, total: counts.total, min_fraction: params.min_valid_fraction });
    }
    if counts.outside == valid {
        let extent = (frame.nx as f64 * frame.resolution, frame.ny as f64 * frame.resolution);
        return Err(PerceptionError::NothingOverArena { valid, width: extent.0, depth: extent.1 });
    }
    let (nx, ny) = (frame.nx, frame.ny);
    let mut solid: Vec<bool> =
        bins.high.iter().zip(&bins.low).map(|(&h, &l)| h >= params.min_points && h as f64 >= params.obstacle_fraction * (h + l) as f64).collect();
    let count = |mask: &[bool]| mask.iter().filter(|&&s| s).count();
    let mut cleaning = Cleaning { classified: count(&solid), ..Cleaning::default() };
    let (open_r, close_r) = (params.open_radius_m / frame.resolution, params.close_radius_m / frame.resolution);
    // Closing first: a sparse capture leaves unseen cells inside obstacles, and opening that
    // mask would eat into them before they are filled.
    solid = erode(nx, ny, &dilate(nx, ny, &solid, close_r), close_r);
    cleaning.closed = count(&solid);
    solid = dilate(nx, ny, &erode(nx, ny, &solid, open_r), open_r);
    cleaning.opened = count(&solid);
    let cell_area = frame.resolution * frame.resolution;
    remove_components(nx, ny, &mut solid, true, |c| (c.cells as f64) * cell_area < params.min_component_m2);
    cleaning.speckle_removed = count(&solid);
    bridge_saddles(nx, ny, &mut solid);
    cleaning.saddles_bridged = count(&solid);
    remove_components(nx, ny, &mut solid, false, |c| !c.touches_border && (c.cells as f64) * cell_area <= params.fill_holes_m2);
    cleaning.holes_filled = count(&solid);
    Ok(Occupancy { frame, solid, bins, cleaning })
}

/// Cells within `radius` cells (centre to centre) of a set cell.
pub fn dilate(nx: usize, ny: usize, mask: &[bool], radius: f64) -> Vec<bool> {
    if radius < 1.0 {
        return mask.to_vec();
    }
    // The transform is exact in squared integer distances; the slack only absorbs the sqrt.
    let limit = (radius + 1e-6) as f32;
    distance_transform(nx, ny, mask).into_iter().map(|d| d <= limit).collect()
}

/// Cells whose whole disc of `radius` cells is set. Outside the grid counts as set, so an
/// obstacle that runs off the arena edge is not eaten from that side.
pub fn erode(nx: usize, ny: usize, mask: &[bool], radius: f64) -> Vec<bool> {
    let complement: Vec<bool> = mask.iter().map(|&s| !s).collect();
    dilate(nx, ny, &complement, radius).into_iter().map(|d| !d).collect()
}

/// A 4-connected region of equal cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Component {
    pub cells: usize,
    pub touches_border: bool,
    /// Its first cell in row-major order.
    pub first: usize,
}

/// Labels the 4-connected components of the cells equal to `value`: `labels[c]` is the index of
/// `c`'s component plus one (0 for the other cells), components numbered in row-major order of
/// their first cell.
pub fn components(nx: usize, ny: usize, mask: &[bool], value: bool) -> (Vec<u32>, Vec<Component>) {
    let mut labels = vec![0u32; nx * ny];
    let mut found = Vec::new();
    let mut stack = Vec::new();
    for start in 0..nx * ny {
        if mask[start] != value || labels[start] != 0 {
            continue;
        }
        let label = found.len() as u32 + 1;
        let mut component = Component { cells: 0, touches_border: false, first: start };
        labels[start] = label;
        stack.push(start);
        while let Some(c) = stack.pop() {
            let (i, j) = (c % nx, c / nx);
            component.cells += 1;
            component.touches_border |= i == 0 || j == 0 || i == nx - 1 || j == ny - 1;
            let neighbours = [(i > 0).then(|| c - 1), (i + 1 < nx).then(|| c + 1), (j > 0).then(|| c - nx), (j + 1 < ny).then(|| c + nx)];
            for n in neighbours.into_iter().flatten() {
                if mask[n] == value && labels[n] == 0 {
                    labels[n] = label;
                    stack.push(n);
                }
            }
        }
        found.push(component);
    }
    (labels, found)
}

/// Flips every component of cells equal to `value` that `doomed` picks.
fn remove_components(nx: usize, ny: usize, mask: &mut [bool], value: bool, doomed: impl Fn(&Component) -> bool) {
    let (labels, found) = components(nx, ny, mask, value);
    let flip: Vec<bool> = found.iter().map(doomed).collect();
    for (cell, &label) in mask.iter_mut().zip(&labels) {
        if label != 0 && flip[label as usize - 1] {
            *cell = !value;
        }
    }
}

/// Fills one free cell of every 2 × 2 block whose solid cells touch only at a corner. Without
/// such saddles 4- and 8-connectivity agree, so every obstacle's outline is a simple polygon
/// and every enclosed free region is a separate loop.
pub fn bridge_saddles(nx: usize, ny: usize, mask: &mut [bool]) {
    loop {
        let mut changed = false;
        for j in 0..ny.saturating_sub(1) {
            for i in 0..nx - 1 {
                let (sw, se, nw, ne) = (j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1);
                if mask[sw] == mask[ne] && mask[se] == mask[nw] && mask[sw] != mask[se] {
                    mask[if mask[sw] { se } else { sw }] = true;
                    changed = true;
                }
            }
        }
        if !changed {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Point2;

    use super::*;

    fn frame(nx: usize, ny: usize) -> GridFrame {
        GridFrame { nx, ny, resolution: 0.01, origin: Point2::origin() }
    }

    fn mask(rows: &[&str]) -> (usize, usize, Vec<bool>) {
        // Rows as drawn, north first; the grid's row 0 is the southern one.
        let (nx, ny) = (rows[0].len(), rows.len());
        let solid = rows.iter().rev().flat_map(|r| r.chars().map(|c| c == '#')).collect();
        (nx, ny, solid)
    }

    #[test]
    fn points_are_binned_by_height_band_and_arena() {
        let mut cloud = PointCloud::default();
        cloud.push(0.005, 0.005, 0.0); // floor of cell (0, 0)
        cloud.push(0.015, 0.005, 0.25); // hit in (1, 0)
        cloud.push(0.015, 0.006, 0.22); // hit in (1, 0), lower
        cloud.push(0.015, 0.005, 5.0); // above the ceiling
        cloud.push(0.5, 0.005, 0.25); // outside a 3 × 2 grid
        cloud.push(f32::NAN, 0.0, 0.0);
        let bins = bin_points(&cloud, &frame(3, 2), (0.17, 1.0));
        assert_eq!(bins.counts, PointCounts { total: 6, invalid: 1, outside: 1, above_ceiling: 1, high: 2, low: 1 });
        assert_eq!(bins.high, [0, 2, 0, 0, 0, 0]);
        assert_eq!(bins.low, [1, 0, 0, 0, 0, 0]);
        assert_eq!(bins.high_z_sum[1], 0.25 + 0.22);
        assert_eq!(bins.high_z_sum[0], 0.0);
    }

    #[test]
    fn morphology_uses_discs_in_cells() {
        let (nx, ny, single) = mask(&[".....", ".....", "..#..", ".....", "....."]);
        let grown = dilate(nx, ny, &single, 1.0);
        let (_, _, plus) = mask(&[".....", "..#..", ".###.", "..#..", "....."]);
        assert_eq!(grown, plus);
        let (_, _, square) = mask(&[".....", ".###.", ".###.", ".###.", "....."]);
        assert_eq!(dilate(nx, ny, &single, 1.5), square);
        assert_eq!(erode(nx, ny, &plus, 1.0), single);
        // An obstacle along the edge keeps its edge cells under erosion.
        let (_, _, edge) = mask(&["##...", "##...", "##...", "##...", "##..."]);
        let (_, _, inner) = mask(&["#....", "#....", "#....", "#....", "#...."]);
        assert_eq!(erode(nx, ny, &edge, 1.0), inner);
    }

    #[test]
    fn components_are_four_connected_and_numbered_in_row_major_order() {
        let (nx, ny, m) = mask(&["#...#", "#..#.", ".....", "##..."]);
        let (labels, found) = components(nx, ny, &m, true);
        assert_eq!(found.len(), 4, "diagonal cells are separate components: {found:?}");
        assert_eq!(found[0], Component { cells: 2, touches_border: true, first: 0 });
        assert_eq!(labels[0], 1);
        assert_eq!(found.iter().map(|c| c.cells).sum::<usize>(), 6);
    }

    #[test]
    fn saddles_are_bridged_until_none_remain() {
        let (nx, ny, mut m) = mask(&["...#", "..#.", ".#..", "#..."]);
        bridge_saddles(nx, ny, &mut m);
        let (_, found) = components(nx, ny, &m, true);
        assert_eq!(found.len(), 1, "the diagonal is one obstacle after bridging");
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let b = [m[j * nx + i], m[j * nx + i + 1], m[(j + 1) * nx + i], m[(j + 1) * nx + i + 1]];
                assert!(!(b[0] == b[3] && b[1] == b[2] && b[0] != b[1]), "saddle left at ({i}, {j})");
            }
        }
    }

    /// A 20 × 20 cm box, 25 cm tall, on a 50 × 50 cm floor: noise speckle, an unseen patch in
    /// the top and a ragged edge all clean up to the exact footprint.
    #[test]
    fn a_noisy_box_cleans_up_to_its_footprint() {
        let frame = frame(50, 50);
        let mut cloud = PointCloud::default();
        let inside = |i: usize, j: usize| (15..35).contains(&i) && (15..35).contains(&j);
        for j in 0..50 {
            for i in 0..50 {
                let (x, y) = (i as f32 * 0.01 + 0.005, j as f32 * 0.01 + 0.005);
                let dropout = (20..23).contains(&i) && (20..23).contains(&j);
                if inside(i, j) && !dropout {
                    cloud.push(x, y, 0.25);
                } else if !inside(i, j) {
                    cloud.push(x, y, 0.0);
                }
            }
        }
        cloud.push(0.055, 0.055, 0.6); // a lone outlier over the floor, seen once
        cloud.push(0.345, 0.255, 0.25); // a spur just outside the east edge
        cloud.push(0.345, 0.255, 0.25);
        let occupancy = occupancy(&cloud, 0, frame, 0.2, &PerceptionParams::default()).unwrap();
        let expected: Vec<bool> = (0..2500).map(|c| inside(c % 50, c / 50)).collect();
        let wrong = occupancy.solid.iter().zip(&expected).filter(|(a, b)| a != b).count();
        // Opening rounds the four corners by one cell each; nothing else may differ.
        assert!(wrong <= 4, "{wrong} cells differ from the footprint: {:?}", occupancy.cleaning);
        assert!(occupancy.cleaning.classified < 400, "the dropout left a hole before cleaning");
    }

    #[test]
    fn broken_captures_are_refused() {
        let p = PerceptionParams::default();
        assert_eq!(occupancy(&PointCloud::default(), 0, frame(3, 3), 0.2, &p), Err(PerceptionError::Empty));
        let mut nans = PointCloud::default();
        nans.push(f32::NAN, 0.0, 0.0);
        nans.push(f32::NAN, 0.0, 0.0);
        nans.push(0.01, 0.01, 0.0);
        assert!(matches!(occupancy(&nans, 0, frame(3, 3), 0.2, &p), Err(PerceptionError::MostlyInvalid { valid: 1, total: 3, .. })));
        let mut millimetres = PointCloud::default();
        millimetres.push(1500.0, 900.0, 250.0);
        let e = occupancy(&millimetres, 0, frame(3, 3), 0.2, &p).unwrap_err();
        assert!(e.to_string().contains("in metres"), "{e}");
    }

    #[test]
    fn parameters_are_checked() {
        let ok = PerceptionParams::default();
        assert_eq!(ok.validate(0.2), Ok(()));
        assert!(PerceptionParams { margin_m: 0.3, ..ok.clone() }.validate(0.2).unwrap_err().contains("margin_m"));
        assert!(PerceptionParams { ceiling_m: 0.1, ..ok.clone() }.validate(0.2).unwrap_err().contains("ceiling_m"));
        assert!(PerceptionParams { obstacle_fraction: 0.0, ..ok.clone() }.validate(0.2).unwrap_err().contains("obstacle_fraction"));
        assert!(PerceptionParams { min_points: 0, ..ok }.validate(0.2).unwrap_err().contains("min_points"));
    }
}
