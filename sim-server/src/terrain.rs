//! The ground under the robot: flat, inclined, a seeded random heightfield, or the slope course.
//!
//! World frame `f_world`: z up, the robot starts at the origin facing +x. Every terrain is a
//! pure function of its [`Terrain`] description and the episode seed, so the same seed builds the
//! same ground bit for bit.
//!
//! Heightfields are stored here as a grid over world (x, y) with y ascending and handed to
//! parry, whose heightfield lives in its local x–z plane with y up; the collider is rotated by
//! +90° about x (local y → world z, local z → world −y), so grid rows are written in reverse.

use rand::RngExt;
use rapier3d::geometry::HeightFieldFlags;
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::parry::utils::Array2;
use rapier3d::prelude::ColliderBuilder;
use shared_types::scenario::{Terrain, REF9_SPACING_M, REF9_VERTICES};
use shared_types::seed::{self, Stream};

pub use shared_types::config::TerrainLayout;

/// Slope course of Table IV: start and end of the 8° rise, and the end of the 8° descent (m).
const SLOPE_UP_START_M: f64 = 1.0;
const SLOPE_PEAK_M: f64 = 1.5;
const SLOPE_DOWN_END_M: f64 = 2.0;
const SLOPE_COURSE_RAD: f64 = 8.0 * std::f64::consts::PI / 180.0;

/// Ref. [9]'s terrain: vertices per side and spacing in `shared_types::scenario`, and how many
/// fields are overlaid (`height_field_iters=2`, each its own body).
const REF9_FIELDS: u64 = 2;
/// Half the footprint the robot is dropped onto at the start, along x and y (m): the standing
/// feet (x ±0.115 m, y ±0.093 m, radius 0.011 m) with a block's width to spare.
const SPAWN_HALF_FOOTPRINT_M: [f64; 2] = [0.2, 0.17];

/// A heightfield grid over world (x, y).
#[derive(Clone, Debug, PartialEq)]
pub struct HeightGrid {
    /// World x of column 0 (m).
    pub x0_m: f64,
    /// World y of row 0 (m).
    pub y0_m: f64,
    /// Spacing (m).
    pub step_m: f64,
    /// Columns (along x).
    pub nx: usize,
    /// Rows (along y).
    pub ny: usize,
    /// Heights, row-major `[iy * nx + ix]` (m).
    pub heights_m: Vec<f64>,
}

impl HeightGrid {
    fn filled(layout: &TerrainLayout, f: impl Fn(f64, f64) -> f64) -> Self {
        Self::filled_at(layout, layout.resolution_m, f)
    }

    fn filled_at(layout: &TerrainLayout, step: f64, f: impl Fn(f64, f64) -> f64) -> Self {
        let nx = ((layout.x_max_m - layout.x_min_m) / step).round() as usize + 1;
        let ny = ((2.0 * layout.half_width_m) / step).round() as usize + 1;
        let x0 = layout.x_min_m;
        let y0 = -layout.half_width_m;
        let mut heights_m = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                heights_m.push(f(x0 + ix as f64 * step, y0 + iy as f64 * step));
            }
        }
        Self {
            x0_m: x0,
            y0_m: y0,
            step_m: step,
            nx,
            ny,
            heights_m,
        }
    }

    /// Height at world (x, y), bilinear between grid points; 0 outside (m). Within a cell the
    /// physics uses two triangles, so this differs from the collision surface by at most the
    /// cell's twist; good for "height above ground" readings, not for contact.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let fx = (x - self.x0_m) / self.step_m;
        let fy = (y - self.y0_m) / self.step_m;
        if fx < 0.0 || fy < 0.0 || fx > (self.nx - 1) as f64 || fy > (self.ny - 1) as f64 {
            return 0.0;
        }
        let ix = (fx.floor() as usize).min(self.nx - 2);
        let iy = (fy.floor() as usize).min(self.ny - 2);
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let h = |i: usize, j: usize| self.heights_m[j * self.nx + i];
        let a = h(ix, iy) * (1.0 - tx) + h(ix + 1, iy) * tx;
        let b = h(ix, iy + 1) * (1.0 - tx) + h(ix + 1, iy + 1) * tx;
        a * (1.0 - ty) + b * ty
    }

    /// Highest grid height within |x| ≤ half[0], |y| ≤ half[1] of the origin, counting the
    /// vertices just outside so the cells under the rectangle are covered; 0 off the grid (m).
    fn max_within(&self, half: [f64; 2]) -> f64 {
        let range = |v0: f64, n: usize, h: f64| {
            let lo = ((-h - v0) / self.step_m).floor().max(0.0) as usize;
            let hi = (((h - v0) / self.step_m).ceil().max(0.0) as usize).min(n - 1);
            lo..=hi
        };
        let mut top = 0.0f64;
        for iy in range(self.y0_m, self.ny, half[1]) {
            for ix in range(self.x0_m, self.nx, half[0]) {
                top = top.max(self.heights_m[iy * self.nx + ix]);
            }
        }
        top
    }

    fn collider(&self) -> ColliderBuilder {
        // parry wants rows along its local z; local z = −world y, so row i is world row ny−1−i.
        let mut data = vec![0.0f32; self.nx * self.ny];
        for i in 0..self.ny {
            let iy = self.ny - 1 - i;
            for j in 0..self.nx {
                // Column-major Array2: index i + j * nrows.
                data[i + j * self.ny] = self.heights_m[iy * self.nx + j] as f32;
            }
        }
        let sx = ((self.nx - 1) as f64 * self.step_m) as f32;
        let sz = ((self.ny - 1) as f64 * self.step_m) as f32;
        let cx = self.x0_m as f32 + sx / 2.0;
        let cy = self.y0_m as f32 + sz / 2.0;
        ColliderBuilder::heightfield_with_flags(
            Array2::new(self.ny, self.nx, data),
            Vector::new(sx, 1.0, sz),
            HeightFieldFlags::FIX_INTERNAL_EDGES,
        )
        .position(Pose::from_parts(
            Vector::new(cx, cy, 0.0),
            Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
        ))
    }
}

/// A built terrain: its description, its grid if it has one, and the colliders to insert.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainModel {
    /// What was asked for.
    pub terrain: Terrain,
    /// The heightfield, for `Rough`, `Blocks` and `Slope`; for `Ref9` the top surface (at each
    /// vertex the highest of the fields and the plane), for readings and drawing.
    pub grid: Option<HeightGrid>,
    /// For `Ref9`, the overlaid fields as Bullet places them, one collider each; else empty.
    pub fields: Vec<HeightGrid>,
}

impl TerrainModel {
    /// Builds the terrain for an episode seed.
    pub fn build(terrain: Terrain, layout: &TerrainLayout, episode_seed: u64) -> Self {
        let (grid, fields) = match terrain {
            Terrain::Flat | Terrain::Incline { .. } => (None, Vec::new()),
            Terrain::Slope => (
                Some(HeightGrid::filled(layout, |x, _| slope_course_height(x))),
                Vec::new(),
            ),
            Terrain::Rough { max_height_m } => (
                Some(rough_grid(layout, max_height_m, episode_seed)),
                Vec::new(),
            ),
            Terrain::Blocks { max_height_m } => (
                Some(blocks_grid(layout, max_height_m, episode_seed)),
                Vec::new(),
            ),
            Terrain::Ref9 { height_m } => {
                let fields: Vec<HeightGrid> = (0..REF9_FIELDS)
                    .map(|k| ref9_field(height_m, episode_seed, k))
                    .collect();
                (Some(top_surface(&fields)), fields)
            }
        };
        Self {
            terrain,
            grid,
            fields,
        }
    }

    /// Ground height the robot is dropped onto at the start (m): the ground under the origin,
    /// except on `Ref9`, which has no start pad, where it is the highest ground under the
    /// standing footprint so that no foot starts inside a block.
    pub fn spawn_height(&self) -> f64 {
        match (&self.terrain, &self.grid) {
            (Terrain::Ref9 { .. }, Some(g)) => g.max_within(SPAWN_HALF_FOOTPRINT_M),
            (
                Terrain::Flat
                | Terrain::Incline { .. }
                | Terrain::Slope
                | Terrain::Rough { .. }
                | Terrain::Blocks { .. }
                | Terrain::Ref9 { .. },
                _,
            ) => self.height_at(0.0, 0.0),
        }
    }

    /// Ground height at world (x, y) (m).
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        match (&self.terrain, &self.grid) {
            (Terrain::Incline { slope_rad }, _) => x * slope_rad.tan(),
            (
                Terrain::Rough { .. }
                | Terrain::Slope
                | Terrain::Blocks { .. }
                | Terrain::Ref9 { .. },
                Some(g),
            ) => g.height_at(x, y),
            // `build` gives every heightfield terrain its grid.
            (
                Terrain::Flat
                | Terrain::Rough { .. }
                | Terrain::Slope
                | Terrain::Blocks { .. }
                | Terrain::Ref9 { .. },
                _,
            ) => 0.0,
        }
    }

    /// Colliders of the ground, in insertion order. A flat plane backs every heightfield (just
    /// below its lowest height, 0) so a robot walking off the edge meets ground, not the void.
    pub fn colliders(&self) -> Vec<ColliderBuilder> {
        match (&self.terrain, &self.grid) {
            (Terrain::Incline { slope_rad }, _) => {
                // Normal of a plane rising along +x by `slope_rad`.
                let (s, c) = (*slope_rad as f32).sin_cos();
                vec![ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(
                    Vector::new(-s, 0.0, c).normalize(),
                ))]
            }
            (Terrain::Ref9 { .. }, _) => {
                // Each field is its own static body, as in PyBullet; the plane's top is z = 0
                // (ref. [9] loads `plane.urdf`), so the parts of the fields below 0 are hidden.
                let mut c: Vec<ColliderBuilder> =
                    self.fields.iter().map(HeightGrid::collider).collect();
                c.push(ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(
                    Vector::Z,
                )));
                c
            }
            (Terrain::Rough { .. } | Terrain::Slope | Terrain::Blocks { .. }, Some(g)) => vec![
                g.collider(),
                ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))
                    .position(Pose::from_translation(Vector::new(0.0, 0.0, -0.002))),
            ],
            // `build` gives every heightfield terrain its grid.
            (
                Terrain::Flat | Terrain::Rough { .. } | Terrain::Slope | Terrain::Blocks { .. },
                _,
            ) => {
                vec![ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(
                    Vector::Z,
                ))]
            }
        }
    }
}

/// Height of the slope course at x (m).
fn slope_course_height(x: f64) -> f64 {
    let t = SLOPE_COURSE_RAD.tan();
    if x <= SLOPE_UP_START_M || x >= SLOPE_DOWN_END_M {
        0.0
    } else if x <= SLOPE_PEAK_M {
        (x - SLOPE_UP_START_M) * t
    } else {
        (SLOPE_DOWN_END_M - x) * t
    }
}

/// Random heights in [0, max] at the corners of `rough_cell_m` cells, interpolated bilinearly,
/// scaled to 0 on the start pad and ramped up around it.
fn rough_grid(layout: &TerrainLayout, max_height_m: f64, episode_seed: u64) -> HeightGrid {
    let mut rng = seed::rng(episode_seed, Stream::Terrain, &[]);
    let cell = layout.rough_cell_m;
    let cx = ((layout.x_max_m - layout.x_min_m) / cell).ceil() as usize + 2;
    let cy = ((2.0 * layout.half_width_m) / cell).ceil() as usize + 2;
    let corners: Vec<f64> = (0..cx * cy)
        .map(|_| rng.random_range(0.0..=1.0) * max_height_m)
        .collect();
    let corner = |i: usize, j: usize| corners[j.min(cy - 1) * cx + i.min(cx - 1)];
    HeightGrid::filled(layout, |x, y| {
        let fx = (x - layout.x_min_m) / cell;
        let fy = (y + layout.half_width_m) / cell;
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let a = corner(i, j) * (1.0 - tx) + corner(i + 1, j) * tx;
        let b = corner(i, j + 1) * (1.0 - tx) + corner(i + 1, j + 1) * tx;
        let h = a * (1.0 - ty) + b * ty;
        // Distance outside the start pad, in the larger of the two directions.
        let d = (x.abs() - layout.flat_start_x_m).max(y.abs() - layout.flat_start_y_m);
        let ramp = (d / layout.ramp_m).clamp(0.0, 1.0);
        h * ramp
    })
}

/// Ref. [9]'s rough terrain (`spotmicro/heightfield.py`): vertices every `blocks_spacing_m`,
/// heights uniform in [0, max) drawn per 2 × 2 block of vertices, so the ground is plateaus
/// one spacing wide joined by one-spacing slopes (up to max / spacing: 56° at 0.104 m). The
/// vertices on the start pad are at 0 (no ramp: the first block beside it is a step).
fn blocks_grid(layout: &TerrainLayout, max_height_m: f64, episode_seed: u64) -> HeightGrid {
    let mut rng = seed::rng(episode_seed, Stream::Terrain, &[]);
    let step = layout.blocks_spacing_m;
    let nx = ((layout.x_max_m - layout.x_min_m) / step).round() as usize + 1;
    let ny = ((2.0 * layout.half_width_m) / step).round() as usize + 1;
    let bx = nx.div_ceil(2);
    let by = ny.div_ceil(2);
    let blocks: Vec<f64> = (0..bx * by)
        .map(|_| rng.random_range(0.0..1.0) * max_height_m)
        .collect();
    let (x0, y0) = (layout.x_min_m, -layout.half_width_m);
    HeightGrid::filled_at(layout, step, |x, y| {
        let ix = ((x - x0) / step).round() as usize;
        let iy = ((y - y0) / step).round() as usize;
        let on_pad = x.abs() <= layout.flat_start_x_m && y.abs() <= layout.flat_start_y_m;
        if on_pad {
            0.0
        } else {
            blocks[(iy / 2) * bx + ix / 2]
        }
    })
}

/// Field `k` of ref. [9]'s terrain, as PyBullet places it. `heightfield.py` draws one height
/// per 2 × 2 block of vertices, `random.uniform(0, range)`, blocks in order of j (along y)
/// then i (along x), and stores it at vertices (2i, 2j), (2i+1, 2j), (2i, 2j+1), (2i+1, 2j+1)
/// of a 256 × 256 grid; the mesh z scale multiplies it, so the heights span [0, `height_m`).
/// `btHeightfieldTerrainShape` puts the shape's origin at the centre of its AABB: x and y
/// centred on the grid (vertices at (−255/2 + i) × 0.07 m), z at the middle of the height
/// range it was given (the data's minimum and maximum); the body sits at the world origin. So
/// a vertex's world height is its drawn height minus (min + max) / 2.
fn ref9_field(height_m: f64, episode_seed: u64, k: u64) -> HeightGrid {
    let mut rng = seed::rng(episode_seed, Stream::Terrain, &[k]);
    let n = REF9_VERTICES;
    let blocks = n / 2;
    let drawn: Vec<f64> = (0..blocks * blocks)
        .map(|_| rng.random_range(0.0..1.0) * height_m)
        .collect();
    let (lo, hi) = drawn
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &h| {
            (lo.min(h), hi.max(h))
        });
    let centre = 0.5 * (lo + hi);
    let mut heights_m = Vec::with_capacity(n * n);
    for iy in 0..n {
        for ix in 0..n {
            heights_m.push(drawn[(iy / 2) * blocks + ix / 2] - centre);
        }
    }
    let half_extent = 0.5 * (n - 1) as f64 * REF9_SPACING_M;
    HeightGrid {
        x0_m: -half_extent,
        y0_m: -half_extent,
        step_m: REF9_SPACING_M,
        nx: n,
        ny: n,
        heights_m,
    }
}

/// The surface a foot meets on overlaid fields over a plane at z = 0: at each vertex the
/// highest of them. Exact on every block's plateau; on the one-spacing slopes between blocks,
/// where two fields' triangles can cross, a vertex-wise maximum interpolated is a reading, not
/// the collision surface.
fn top_surface(fields: &[HeightGrid]) -> HeightGrid {
    let mut top = fields[0].clone();
    for (i, h) in top.heights_m.iter_mut().enumerate() {
        *h = fields.iter().map(|f| f.heights_m[i]).fold(0.0, f64::max);
    }
    top
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_course_matches_table_iv() {
        assert_eq!(slope_course_height(0.5), 0.0);
        let peak = slope_course_height(1.5);
        assert!((peak - 0.5 * SLOPE_COURSE_RAD.tan()).abs() < 1e-12);
        assert_eq!(slope_course_height(2.5), 0.0);
    }

    #[test]
    fn rough_is_seeded_bounded_and_flat_at_start() {
        let l = TerrainLayout {
            x_max_m: 6.0,
            ..TerrainLayout::default()
        };
        let t = Terrain::Rough {
            max_height_m: 0.104,
        };
        let a = TerrainModel::build(t, &l, 11);
        let b = TerrainModel::build(t, &l, 11);
        let c = TerrainModel::build(t, &l, 12);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let g = a.grid.as_ref().unwrap();
        assert!(g.heights_m.iter().all(|h| (0.0..=0.104).contains(h)));
        assert!(g.heights_m.iter().any(|h| *h > 0.09));
        assert_eq!(a.height_at(0.0, 0.0), 0.0);
        assert_eq!(a.height_at(0.1, -0.1), 0.0);
        assert_eq!(a.height_at(-0.1, 0.1), 0.0);
    }

    /// The README's rough terrain, with the default layout: a 0.1 m grid over 106 m × 24 m,
    /// heights bilinear between the corners of 0.5 m cells, the start pad at 0 and a 0.6 m ramp.
    #[test]
    fn rough_default_geometry_is_the_readmes() {
        let l = TerrainLayout::default();
        let max = 0.104;
        let a = TerrainModel::build(Terrain::Rough { max_height_m: max }, &l, 3);
        let g = a.grid.as_ref().unwrap();
        assert_eq!(g.step_m, 0.1);
        let extent = |n: usize| (n - 1) as f64 * g.step_m;
        assert!(
            (extent(g.nx) - 106.0).abs() < 1e-9,
            "{} m along x",
            extent(g.nx)
        );
        assert!(
            (extent(g.ny) - 24.0).abs() < 1e-9,
            "{} m along y",
            extent(g.ny)
        );
        assert_eq!((g.x0_m, g.y0_m), (-1.0, -12.0));
        // Bilinear within a 0.5 m cell, beyond the ramp: along x at fixed y, the grid points
        // of one cell lie on a straight line, and the line bends at the cell's corners.
        let h = |ix: usize, iy: usize| g.heights_m[iy * g.nx + ix];
        let iy = 180; // y = +6 m, far from the pad
        let line = |i0: usize| (1..5).map(move |k| h(i0 + k, iy) - h(i0 + k - 1, iy));
        for i0 in [100, 105, 500] {
            let d: Vec<f64> = line(i0).collect();
            assert!(
                d.iter().all(|x| (x - d[0]).abs() < 1e-12),
                "cell at ix {i0}: {d:?}"
            );
        }
        let bends = (100..600)
            .step_by(5)
            .filter(|&i0| {
                let before = h(i0, iy) - h(i0 - 1, iy);
                let after = h(i0 + 1, iy) - h(i0, iy);
                (before - after).abs() > 1e-9
            })
            .count();
        assert!(
            bends > 90,
            "the slope changes at most 0.5 m corners: {bends} of 100"
        );
        // The pad is flat; the ramp reaches full height 0.6 m beyond it: heights scale with
        // the distance beyond the pad over the ramp.
        let ix = |x: f64| ((x - g.x0_m) / g.step_m).round() as usize;
        let iy0 = ((0.0 - g.y0_m) / g.step_m).round() as usize;
        for (x, dy) in [(0.1, 0), (-0.1, 0), (0.0, 1), (0.1, 1)] {
            let y = dy as f64 * g.step_m;
            assert_eq!(h(ix(x), iy0 + dy), 0.0, "the pad at x {x} m, y {y} m");
        }
        // Its edge at x = 0.2 m (a grid point, 0.2 + 2e-16 in f64) is 0 but for rounding.
        assert!(h(ix(0.2), iy0) < 1e-15);
        let in_ramp = (ix(0.3)..=ix(0.7)).all(|i| {
            let x = g.x0_m + i as f64 * g.step_m;
            h(i, iy0) <= max * (x - 0.2) / 0.6 + 1e-12
        });
        assert!(in_ramp, "heights in the ramp stay under the ramp's line");
        let beyond = (ix(0.8)..ix(20.0)).map(|i| h(i, iy0)).fold(0.0, f64::max);
        assert!(beyond > 0.9 * max, "full height beyond the ramp: {beyond}");
    }

    /// `incline:DEG` rises along +x: the collision surface under x = 1 m is tan(θ) m up and
    /// the one under x = −1 m as far down; across y it is level.
    #[test]
    fn incline_rises_along_plus_x() {
        use rapier3d::parry::query::Ray;
        let slope_rad = 10f64.to_radians();
        let t = TerrainModel::build(Terrain::Incline { slope_rad }, &TerrainLayout::default(), 0);
        let [ground] = t.colliders().try_into().expect("one collider");
        let ground = ground.build();
        let surface_z = |x: f32, y: f32| {
            let ray = Ray::new(Vector::new(x, y, 10.0), Vector::new(0.0, 0.0, -1.0));
            let toi = ground
                .shape()
                .cast_ray(ground.position(), &ray, 100.0, true)
                .expect("the ray meets the ground");
            10.0 - toi
        };
        let rise = slope_rad.tan() as f32;
        assert!(
            (surface_z(1.0, 0.0) - rise).abs() < 1e-5,
            "{}",
            surface_z(1.0, 0.0)
        );
        assert!((surface_z(-1.0, 0.0) + rise).abs() < 1e-5);
        assert!((surface_z(1.0, 3.0) - surface_z(1.0, -3.0)).abs() < 1e-5);
        assert!((t.height_at(1.0, 0.0) - slope_rad.tan()).abs() < 1e-12);
    }

    #[test]
    fn blocks_are_two_by_two_plateaus_at_ref_9_spacing() {
        let l = TerrainLayout {
            x_max_m: 4.0,
            half_width_m: 1.0,
            ..TerrainLayout::default()
        };
        let t = Terrain::Blocks { max_height_m: 0.08 };
        let a = TerrainModel::build(t, &l, 5);
        assert_eq!(a, TerrainModel::build(t, &l, 5));
        assert_ne!(a, TerrainModel::build(t, &l, 6));
        let g = a.grid.as_ref().unwrap();
        assert!((g.step_m - 0.07).abs() < 1e-12);
        assert!(g.heights_m.iter().all(|h| (0.0..0.08).contains(h)));
        // Vertices 2k and 2k+1 share a height along both axes (off the start pad).
        let h = |ix: usize, iy: usize| g.heights_m[iy * g.nx + ix];
        let (ix, iy) = (40, 2);
        assert_eq!(h(ix, iy), h(ix + 1, iy));
        assert_eq!(h(ix, iy), h(ix, iy + 1));
        assert_eq!(h(ix, iy), h(ix + 1, iy + 1));
        assert_ne!(h(ix, iy), h(ix + 2, iy));
        assert_eq!(a.height_at(0.0, 0.0), 0.0);
    }

    /// `ref9:H` is PyBullet's build of ref. [9]'s terrain: two fields of 2 × 2-vertex blocks,
    /// each re-centred on its height range, over a plane at z = 0. Checked on the colliders
    /// themselves (rays from above): blocks protrude at most H/2, nothing below the plane is
    /// reachable, the surface on each plateau is the higher field's, and beyond the 17.85 m
    /// patch there is only the plane.
    #[test]
    fn ref9_is_pybullets_overlaid_centred_patch_on_a_plane() {
        use rapier3d::parry::query::Ray;
        let h = 0.104;
        let t = Terrain::Ref9 { height_m: h };
        let l = TerrainLayout::default();
        let a = TerrainModel::build(t, &l, 21);
        assert_eq!(a, TerrainModel::build(t, &l, 21));
        assert_ne!(a, TerrainModel::build(t, &l, 22));
        assert_eq!(a.fields.len(), 2);
        assert_ne!(a.fields[0].heights_m, a.fields[1].heights_m);
        for f in &a.fields {
            assert_eq!((f.nx, f.ny), (256, 256));
            assert!((f.step_m - 0.07).abs() < 1e-15);
            assert!((f.x0_m + 8.925).abs() < 1e-12 && (f.y0_m + 8.925).abs() < 1e-12);
            // Centred on the range of what was drawn: lowest and highest are ±range/2, and
            // with 16 384 draws in [0, H) the range is H but for a few parts in 10⁴.
            let lo = f.heights_m.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = f
                .heights_m
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((lo + hi).abs() < 1e-15, "centred: {lo} {hi}");
            assert!(hi < h / 2.0 && hi > 0.499 * h, "{hi}");
            // One height per 2 × 2 block of vertices.
            let v = |ix: usize, iy: usize| f.heights_m[iy * f.nx + ix];
            for (ix, iy) in [(0, 0), (10, 40), (254, 254)] {
                assert_eq!(v(ix, iy), v(ix + 1, iy));
                assert_eq!(v(ix, iy), v(ix, iy + 1));
                assert_eq!(v(ix, iy), v(ix + 1, iy + 1));
            }
            assert_ne!(v(10, 40), v(12, 40));
        }
        let colliders: Vec<_> = a.colliders().into_iter().map(|c| c.build()).collect();
        assert_eq!(colliders.len(), 3, "two fields and the plane");
        let surface_z = |x: f64, y: f64| {
            let ray = Ray::new(
                Vector::new(x as f32, y as f32, 1.0),
                Vector::new(0.0, 0.0, -1.0),
            );
            let toi = colliders
                .iter()
                .filter_map(|c| c.shape().cast_ray(c.position(), &ray, 10.0, true))
                .fold(f32::INFINITY, f32::min);
            f64::from(1.0 - toi)
        };
        // On each plateau (the middle of a block) the surface is the higher of the two
        // fields' blocks, or the plane where both are below it.
        let block_z = |f: &HeightGrid, i: usize, j: usize| f.heights_m[2 * j * f.nx + 2 * i];
        let (mut protruding, mut plane, mut top) = (0, 0, 0.0f64);
        for j in (0..128).step_by(3) {
            for i in (0..128).step_by(3) {
                let x = a.fields[0].x0_m + (2 * i) as f64 * 0.07 + 0.035;
                let y = a.fields[0].y0_m + (2 * j) as f64 * 0.07 + 0.035;
                let want = block_z(&a.fields[0], i, j)
                    .max(block_z(&a.fields[1], i, j))
                    .max(0.0);
                let z = surface_z(x, y);
                assert!((z - want).abs() < 2e-6, "block ({i}, {j}): {z} vs {want}");
                assert!(z >= -1e-6, "nothing below the plane");
                if want > 0.0 {
                    protruding += 1;
                } else {
                    plane += 1;
                }
                top = top.max(z);
            }
        }
        // Both fields below 0 on a quarter of the blocks; the highest protrusion is H/2.
        let share = plane as f64 / (plane + protruding) as f64;
        assert!(
            (0.2..0.3).contains(&share),
            "{share} of plateaus on the plane"
        );
        assert!(top <= h / 2.0 + 1e-6 && top > 0.45 * h, "{top}");
        // The readings' grid agrees with the colliders on plateaus.
        let g = a.grid.as_ref().unwrap();
        assert!(
            (a.height_at(g.x0_m + 0.035, g.y0_m + 0.035)
                - surface_z(g.x0_m + 0.035, g.y0_m + 0.035))
            .abs()
                < 2e-6
        );
        // The patch ends at ±8.925 m: just inside, blocks; beyond, only the plane.
        let inside = (0..40)
            .filter(|k| surface_z(8.89, -2.0 + 0.1 * *k as f64) > 1e-4)
            .count();
        assert!(
            inside > 20,
            "{inside} of 40 points just inside the edge are on blocks"
        );
        for (x, y) in [
            (8.96, 0.0),
            (9.5, 3.0),
            (-9.0, 0.0),
            (0.0, 8.96),
            (0.0, -20.0),
            (50.0, 0.0),
        ] {
            assert!(
                surface_z(x, y).abs() < 1e-6,
                "({x}, {y}): {}",
                surface_z(x, y)
            );
            assert_eq!(a.height_at(x, y), 0.0);
        }
        // No start pad: the robot is dropped onto the highest ground under its feet.
        assert!(a.spawn_height() >= a.height_at(0.0, 0.0));
        assert!(a.spawn_height() <= h / 2.0);
    }

    /// Every terrain but `ref9` drops the robot onto the ground under the origin, as before.
    #[test]
    fn spawn_height_is_the_origins_off_ref9() {
        let l = TerrainLayout::default();
        for t in [
            Terrain::Flat,
            Terrain::Rough {
                max_height_m: 0.104,
            },
            Terrain::Blocks { max_height_m: 0.08 },
            Terrain::Slope,
        ] {
            let m = TerrainModel::build(t, &l, 4);
            assert_eq!(m.spawn_height().to_bits(), m.height_at(0.0, 0.0).to_bits());
            assert!(m.fields.is_empty());
        }
    }
}
