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
use shared_types::scenario::Terrain;
use shared_types::seed::{self, Stream};

pub use shared_types::config::TerrainLayout;

/// Slope course of Table IV: start and end of the 8° rise, and the end of the 8° descent (m).
const SLOPE_UP_START_M: f64 = 1.0;
const SLOPE_PEAK_M: f64 = 1.5;
const SLOPE_DOWN_END_M: f64 = 2.0;
const SLOPE_COURSE_RAD: f64 = 8.0 * std::f64::consts::PI / 180.0;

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
    /// The heightfield, for `Rough` and `Slope`.
    pub grid: Option<HeightGrid>,
}

impl TerrainModel {
    /// Builds the terrain for an episode seed.
    pub fn build(terrain: Terrain, layout: &TerrainLayout, episode_seed: u64) -> Self {
        let grid = match terrain {
            Terrain::Flat | Terrain::Incline { .. } => None,
            Terrain::Slope => Some(HeightGrid::filled(layout, |x, _| slope_course_height(x))),
            Terrain::Rough { max_height_m } => Some(rough_grid(layout, max_height_m, episode_seed)),
            Terrain::Blocks { max_height_m } => {
                Some(blocks_grid(layout, max_height_m, episode_seed))
            }
        };
        Self { terrain, grid }
    }

    /// Ground height at world (x, y) (m).
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        match (&self.terrain, &self.grid) {
            (Terrain::Incline { slope_rad }, _) => x * slope_rad.tan(),
            (Terrain::Rough { .. } | Terrain::Slope | Terrain::Blocks { .. }, Some(g)) => {
                g.height_at(x, y)
            }
            // `build` gives every heightfield terrain its grid.
            (
                Terrain::Flat | Terrain::Rough { .. } | Terrain::Slope | Terrain::Blocks { .. },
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
}
