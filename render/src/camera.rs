//! The pinhole camera: world points (`f_world`, m) to pixels and depth.

/// A point or direction in `f_world` (m).
pub type Vec3 = [f64; 3];

pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn normalize(a: Vec3) -> Vec3 {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        a
    }
}

/// Rotates `v` by the unit quaternion `q = [x, y, z, w]`.
pub(crate) fn rotate(q: [f64; 4], v: Vec3) -> Vec3 {
    let u = [q[0], q[1], q[2]];
    let w = q[3];
    // v' = v + 2w (u × v) + 2 u × (u × v)
    let t = scale(cross(u, v), 2.0);
    add(add(v, scale(t, w)), cross(u, t))
}

/// A camera at `eye` looking at `target`, world z up, with a vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    focal_px: f64,
    cx: f64,
    cy: f64,
}

/// Points nearer than this in front of the eye (m) are clipped.
pub(crate) const NEAR_M: f64 = 0.02;

impl Camera {
    /// A camera for an image of `width` × `height` pixels with vertical field of view
    /// `fov_y_rad`. `target` must not be straight above or below `eye`.
    pub fn look_at(eye: Vec3, target: Vec3, fov_y_rad: f64, width: u32, height: u32) -> Camera {
        let forward = normalize(sub(target, eye));
        let right = normalize(cross(forward, [0.0, 0.0, 1.0]));
        let up = cross(right, forward);
        Camera {
            eye,
            right,
            up,
            forward,
            focal_px: f64::from(height) / 2.0 / (fov_y_rad / 2.0).tan(),
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
        }
    }

    /// A world point in camera coordinates: (right, up, depth along the view axis), m.
    pub(crate) fn view_of(&self, p: Vec3) -> Vec3 {
        let d = sub(p, self.eye);
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// A camera-coordinate point (depth > 0) as pixel x, pixel y (down) and depth (m).
    pub(crate) fn project_view(&self, v: Vec3) -> Vec3 {
        [
            self.cx + self.focal_px * v[0] / v[2],
            self.cy - self.focal_px * v[1] / v[2],
            v[2],
        ]
    }

    /// A world point as pixel x, y and depth, or `None` behind the near plane.
    pub fn project(&self, p: Vec3) -> Option<Vec3> {
        let v = self.view_of(p);
        (v[2] >= NEAR_M).then(|| self.project_view(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_is_the_image_centre_and_up_is_up() {
        let cam = Camera::look_at([-1.0, 2.0, 1.0], [0.0, 0.0, 0.0], 0.8, 480, 360);
        let c = cam.project([0.0, 0.0, 0.0]).unwrap();
        assert!((c[0] - 240.0).abs() < 1e-9 && (c[1] - 180.0).abs() < 1e-9);
        let above = cam.project([0.0, 0.0, 0.1]).unwrap();
        assert!(above[1] < c[1], "a higher point is higher in the image");
        assert!(cam.project([-2.0, 4.0, 2.0]).is_none(), "behind the eye");
    }

    #[test]
    fn a_quarter_turn_about_z_takes_x_to_y() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = rotate([0.0, 0.0, h, h], [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12 && v[2].abs() < 1e-12);
    }
}
