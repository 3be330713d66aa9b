//! Unit triangle meshes of the URDF primitives, scaled and posed per frame: a cube of half
//! extent 1, a cylinder of radius 1 and half length 1 along z, a sphere of radius 1.

use crate::camera::Vec3;
use std::f64::consts::TAU;

/// Segments around a cylinder or sphere.
const SEGMENTS: usize = 14;
/// Rings of a sphere, pole to pole.
const RINGS: usize = 8;

pub(crate) struct UnitMeshes {
    pub cube: Vec<[Vec3; 3]>,
    pub cylinder: Vec<[Vec3; 3]>,
    pub sphere: Vec<[Vec3; 3]>,
}

impl UnitMeshes {
    pub fn new() -> UnitMeshes {
        UnitMeshes {
            cube: cube(),
            cylinder: cylinder(),
            sphere: sphere(),
        }
    }
}

fn quad(out: &mut Vec<[Vec3; 3]>, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
    out.push([a, b, c]);
    out.push([a, c, d]);
}

fn cube() -> Vec<[Vec3; 3]> {
    let mut t = Vec::with_capacity(12);
    let v = |x: f64, y: f64, z: f64| [x, y, z];
    for s in [-1.0, 1.0] {
        quad(
            &mut t,
            v(s, -1.0, -1.0),
            v(s, 1.0, -1.0),
            v(s, 1.0, 1.0),
            v(s, -1.0, 1.0),
        );
        quad(
            &mut t,
            v(-1.0, s, -1.0),
            v(1.0, s, -1.0),
            v(1.0, s, 1.0),
            v(-1.0, s, 1.0),
        );
        quad(
            &mut t,
            v(-1.0, -1.0, s),
            v(1.0, -1.0, s),
            v(1.0, 1.0, s),
            v(-1.0, 1.0, s),
        );
    }
    t
}

fn circle(k: usize) -> (f64, f64) {
    let a = TAU * k as f64 / SEGMENTS as f64;
    (a.cos(), a.sin())
}

fn cylinder() -> Vec<[Vec3; 3]> {
    let mut t = Vec::with_capacity(4 * SEGMENTS);
    for k in 0..SEGMENTS {
        let (c0, s0) = circle(k);
        let (c1, s1) = circle(k + 1);
        quad(
            &mut t,
            [c0, s0, -1.0],
            [c1, s1, -1.0],
            [c1, s1, 1.0],
            [c0, s0, 1.0],
        );
        t.push([[0.0, 0.0, 1.0], [c0, s0, 1.0], [c1, s1, 1.0]]);
        t.push([[0.0, 0.0, -1.0], [c1, s1, -1.0], [c0, s0, -1.0]]);
    }
    t
}

fn sphere() -> Vec<[Vec3; 3]> {
    let mut t = Vec::with_capacity(2 * SEGMENTS * RINGS);
    let point = |ring: usize, k: usize| {
        let polar = std::f64::consts::PI * ring as f64 / RINGS as f64;
        let (c, s) = circle(k);
        [polar.sin() * c, polar.sin() * s, polar.cos()]
    };
    for ring in 0..RINGS {
        for k in 0..SEGMENTS {
            let (a, b) = (point(ring, k), point(ring, k + 1));
            let (c, d) = (point(ring + 1, k + 1), point(ring + 1, k));
            if ring > 0 {
                t.push([a, b, c]);
            }
            if ring + 1 < RINGS {
                t.push([a, c, d]);
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_meshes_stay_inside_their_bounds() {
        let m = UnitMeshes::new();
        assert_eq!(m.cube.len(), 12);
        let inside = |tris: &[[Vec3; 3]], r: f64| {
            tris.iter().flatten().all(|v| {
                v.iter().all(|c| c.abs() <= 1.0 + 1e-12) && (v[0] * v[0] + v[1] * v[1]).sqrt() <= r
            })
        };
        assert!(inside(&m.cylinder, 1.0 + 1e-12));
        assert!(inside(&m.sphere, 1.0 + 1e-12));
        for v in m.sphere.iter().flatten() {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-12);
        }
    }
}
