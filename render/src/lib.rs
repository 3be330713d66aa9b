//! Pictures of a quadsim episode step without a GPU, a display or OpenGL: a small z-buffered
//! software rasterizer of the robot's URDF collision shapes (boxes, cylinders, spheres, as the
//! Rerun recordings carry them), the ground as a shaded heightfield strip under the robot, and
//! overlays: each foot's contact state and its ground reaction force as an arrow.
//!
//! The input is the plain-data model Rerun recordings are made of ([`quadsim_scene::model`]):
//! a [`RobotModel`] and a [`StepFrame`] (link poses, feet, GRFs, contacts, all in `f_world`:
//! x forward, y left, z up, m and N), plus the ground as a height function. The output is
//! `width × height` RGB8 pixels, row-major from the top. A frame is a pure function of its
//! inputs: f64 arithmetic in a fixed order, no threads, no clock, so the same step gives the
//! same bytes.
//!
//! The camera looks at the base from a fixed world offset (behind, to the left, above: a
//! three-quarter view) and follows the base's position, not its heading, so the ground
//! visibly passes under a walking robot.

mod camera;
mod raster;
mod shapes;

pub use camera::{Camera, Vec3};
pub use raster::Rgb;

use camera::{add, cross, dot, normalize, rotate, scale, sub};
use quadsim_scene::{LinkShape, Pose, RobotModel, StepFrame, NUM_FEET};
use raster::Canvas;

/// Largest image side accepted (pixels).
pub const MAX_SIDE_PX: u32 = 8192;

/// Why a renderer cannot be made or an image not written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A side is 0 or above [`MAX_SIDE_PX`].
    #[error("render size {width} × {height}: each side must be 1 to {MAX_SIDE_PX} pixels")]
    Size {
        /// Width asked for (px).
        width: u32,
        /// Height asked for (px).
        height: u32,
    },
    /// An option is not finite or out of its range.
    #[error("render option {name} = {value}: {why}")]
    Option {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        why: &'static str,
    },
    /// The frame has another number of link poses than the robot has links.
    #[error("the frame poses {poses} links; the robot has {links}")]
    Links {
        /// Poses in the frame.
        poses: usize,
        /// Links of the robot.
        links: usize,
    },
    /// Encoding the PNG failed.
    #[error("PNG: {0}")]
    Png(#[from] png::EncodingError),
}

/// What a picture shows and how big it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Vertical field of view (rad).
    pub fov_y_rad: f64,
    /// Eye position relative to the base origin, `f_world` (m).
    pub eye_offset_m: Vec3,
    /// The ground strip drawn: this far from the base along world x and y (m).
    pub ground_half_extent_m: [f64; 2],
    /// GRF arrow length per newton (m/N).
    pub grf_m_per_n: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 480,
            height: 360,
            fov_y_rad: 40f64.to_radians(),
            eye_offset_m: [-0.45, 0.80, 0.38],
            ground_half_extent_m: [1.4, 0.9],
            grf_m_per_n: 0.006,
        }
    }
}

impl RenderOptions {
    fn check(&self) -> Result<(), RenderError> {
        if !(1..=MAX_SIDE_PX).contains(&self.width) || !(1..=MAX_SIDE_PX).contains(&self.height) {
            return Err(RenderError::Size {
                width: self.width,
                height: self.height,
            });
        }
        let bad = |name, value: f64, why| Err(RenderError::Option { name, value, why });
        if !(self.fov_y_rad > 0.0 && self.fov_y_rad < 3.0) {
            return bad("fov_y_rad", self.fov_y_rad, "must be in (0, 3) rad");
        }
        let off = self.eye_offset_m;
        if !off.iter().all(|v| v.is_finite()) || off[0].hypot(off[1]) < 1e-3 {
            return bad(
                "eye_offset_m",
                off[0].hypot(off[1]),
                "must be finite and not straight above or below the base",
            );
        }
        for v in self.ground_half_extent_m {
            if !(v > 0.0 && v <= 50.0) {
                return bad("ground_half_extent_m", v, "must be in (0, 50] m");
            }
        }
        if !(self.grf_m_per_n.is_finite() && self.grf_m_per_n >= 0.0) {
            return bad("grf_m_per_n", self.grf_m_per_n, "must be finite and ≥ 0");
        }
        Ok(())
    }
}

/// The ground to draw: its height at world (x, y) (m) and the spacing it is sampled at (m).
pub struct Ground<'a> {
    /// Ground height at world (x, y) (m).
    pub height_at: &'a dyn Fn(f64, f64) -> f64,
    /// Spacing of the drawn grid (m); the terrain's own grid spacing shows its cells. Clamped
    /// to at least 2 cm.
    pub step_m: f64,
}

const SKY_TOP: Rgb = [150, 185, 225];
const SKY_BOTTOM: Rgb = [230, 236, 242];
const BASE: Rgb = [230, 140, 50];
const LEG: Rgb = [70, 110, 170];
const STANCE: Rgb = [40, 190, 60];
const SWING: Rgb = [140, 140, 140];
const GRF: Rgb = [215, 25, 25];
const GROUND_LOW: [f64; 3] = [118.0, 146.0, 96.0];
const GROUND_HIGH: [f64; 3] = [176.0, 150.0, 108.0];
/// Heights mapped onto [`GROUND_LOW`] … [`GROUND_HIGH`] (m).
const GROUND_TINT_M: f64 = 0.12;
/// Foot markers are drawn this much larger than the URDF foot spheres (m).
const FOOT_MARKER_M: f64 = 0.016;

/// Draws frames of one size. Holds the image and depth buffers and the unit meshes, reused
/// from frame to frame.
pub struct Renderer {
    opts: RenderOptions,
    canvas: Canvas,
    meshes: shapes::UnitMeshes,
    heights: Vec<f64>,
}

/// Direction towards the light, `f_world` (from above, ahead, to the left).
fn light() -> Vec3 {
    normalize([0.35, 0.45, 0.82])
}

fn shade(c: [f64; 3], n: Vec3) -> Rgb {
    // Two-sided: the meshes need no consistent winding.
    let k = 0.42 + 0.58 * dot(n, light()).abs();
    c.map(|v| (v * k).round().clamp(0.0, 255.0) as u8)
}

fn rgbf(c: Rgb) -> [f64; 3] {
    c.map(f64::from)
}

fn pose_point(p: &Pose, v: Vec3) -> Vec3 {
    add(rotate(p.rotation_xyzw, v), p.translation_m)
}

fn compose(a: &Pose, b: &Pose) -> Pose {
    let [x1, y1, z1, w1] = a.rotation_xyzw;
    let [x2, y2, z2, w2] = b.rotation_xyzw;
    Pose::new(
        pose_point(a, b.translation_m),
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
    )
}

impl Renderer {
    /// A renderer for frames of `opts.width × opts.height`.
    pub fn new(opts: RenderOptions) -> Result<Renderer, RenderError> {
        opts.check()?;
        Ok(Renderer {
            opts,
            canvas: Canvas::new(opts.width as usize, opts.height as usize),
            meshes: shapes::UnitMeshes::new(),
            heights: Vec::new(),
        })
    }

    /// The options it draws with.
    pub fn options(&self) -> &RenderOptions {
        &self.opts
    }

    /// Draws `frame` of `robot` on `ground`; returns the pixels (RGB8, `height` rows of
    /// `width`, from the top).
    pub fn render(
        &mut self,
        robot: &RobotModel,
        frame: &StepFrame<'_>,
        ground: &Ground<'_>,
    ) -> Result<&[u8], RenderError> {
        let poses = frame.link_poses_f_world;
        if poses.len() != robot.links.len() {
            return Err(RenderError::Links {
                poses: poses.len(),
                links: robot.links.len(),
            });
        }
        let root = robot
            .links
            .iter()
            .position(|l| l.parent.is_none())
            .unwrap_or(0);
        let target = poses.get(root).map_or([0.0; 3], |p| p.translation_m);
        let o = self.opts;
        let cam = Camera::look_at(
            add(target, o.eye_offset_m),
            target,
            o.fov_y_rad,
            o.width,
            o.height,
        );
        self.canvas.clear(SKY_TOP, SKY_BOTTOM);
        self.ground(&cam, target, ground);
        for (i, (link, pose)) in robot.links.iter().zip(poses).enumerate() {
            let colour = rgbf(if i == root { BASE } else { LEG });
            for g in &link.geometry {
                let p = compose(pose, &g.pose_f_link);
                let c = g.color_rgba.map_or(colour, |c| rgbf([c[0], c[1], c[2]]));
                self.shape(&cam, &p, g.shape, c);
            }
        }
        for f in 0..NUM_FEET {
            let c = rgbf(if frame.contact[f] { STANCE } else { SWING });
            let marker = Pose::from_translation(frame.foot_pos_f_world[f]);
            let shape = LinkShape::Sphere {
                radius_m: FOOT_MARKER_M,
            };
            self.shape(&cam, &marker, shape, c);
        }
        for f in 0..NUM_FEET {
            let from = frame.foot_pos_f_world[f];
            let to = add(from, scale(frame.grf_f_world_n[f], o.grf_m_per_n));
            self.arrow(&cam, from, to);
        }
        self.contact_panel(&frame.contact);
        Ok(&self.canvas.rgb)
    }

    /// The pixels of the last frame (RGB8, from the top).
    pub fn pixels(&self) -> &[u8] {
        &self.canvas.rgb
    }

    /// The last frame as a PNG file's bytes.
    pub fn png(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.opts.width, self.opts.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.canvas.rgb)?;
            w.finish()?;
        }
        Ok(out)
    }

    /// The ground strip around `target`: a grid aligned to world multiples of the step (so it
    /// does not swim as the camera follows), two flat-shaded triangles per cell, tinted by
    /// height and checkered by cell so that motion over flat ground shows.
    fn ground(&mut self, cam: &Camera, target: Vec3, ground: &Ground<'_>) {
        let step = if ground.step_m.is_finite() {
            ground.step_m.max(0.02)
        } else {
            0.1
        };
        let [hx, hy] = self.opts.ground_half_extent_m;
        let ix0 = ((target[0] - hx) / step).floor() as i64;
        let ix1 = ((target[0] + hx) / step).ceil() as i64;
        let iy0 = ((target[1] - hy) / step).floor() as i64;
        let iy1 = ((target[1] + hy) / step).ceil() as i64;
        let (nx, ny) = ((ix1 - ix0 + 1) as usize, (iy1 - iy0 + 1) as usize);
        self.heights.clear();
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                self.heights
                    .push((ground.height_at)(ix as f64 * step, iy as f64 * step));
            }
        }
        let node = |h: &[f64], i: usize, j: usize| -> Vec3 {
            [
                (ix0 + i as i64) as f64 * step,
                (iy0 + j as i64) as f64 * step,
                h[j * nx + i],
            ]
        };
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let h = &self.heights;
                let (a, b) = (node(h, i, j), node(h, i + 1, j));
                let (c, d) = (node(h, i + 1, j + 1), node(h, i, j + 1));
                let mean = (a[2] + b[2] + c[2] + d[2]) / 4.0;
                let t = (mean / GROUND_TINT_M).clamp(0.0, 1.0);
                let checker = if (ix0 + i as i64 + iy0 + j as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    0.9
                };
                let base: [f64; 3] = std::array::from_fn(|k| {
                    (GROUND_LOW[k] + (GROUND_HIGH[k] - GROUND_LOW[k]) * t) * checker
                });
                for tri in [[a, b, c], [a, c, d]] {
                    let n = normalize(cross(sub(tri[1], tri[0]), sub(tri[2], tri[0])));
                    self.canvas.triangle(cam, tri, shade(base, n));
                }
            }
        }
    }

    /// One primitive posed in `f_world`.
    fn shape(&mut self, cam: &Camera, pose: &Pose, shape: LinkShape, c: [f64; 3]) {
        let (mesh, s) = match shape {
            LinkShape::Box { half_extents_m } => (&self.meshes.cube, half_extents_m),
            LinkShape::Cylinder {
                radius_m,
                half_length_m,
            } => (&self.meshes.cylinder, [radius_m, radius_m, half_length_m]),
            LinkShape::Sphere { radius_m } => (&self.meshes.sphere, [radius_m; 3]),
        };
        for tri in mesh {
            let w = tri.map(|v| pose_point(pose, [v[0] * s[0], v[1] * s[1], v[2] * s[2]]));
            let n = normalize(cross(sub(w[1], w[0]), sub(w[2], w[0])));
            self.canvas.triangle(cam, w, shade(c, n));
        }
    }

    /// An arrow from `from` to `to` (world), drawn over everything.
    fn arrow(&mut self, cam: &Camera, from: Vec3, to: Vec3) {
        let (Some(a), Some(b)) = (cam.project(from), cam.project(to)) else {
            return;
        };
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if len < 1.0 {
            return;
        }
        self.canvas.line([a[0], a[1]], [b[0], b[1]], 2.5, GRF);
        let head = len.min(8.0);
        let (ux, uy) = (dx / len, dy / len);
        let (c, s) = (0.45f64.cos(), 0.45f64.sin());
        for sign in [1.0, -1.0] {
            let (rx, ry) = (ux * c - sign * uy * s, sign * ux * s + uy * c);
            let tip = [b[0] - rx * head, b[1] - ry * head];
            self.canvas.line([b[0], b[1]], tip, 2.5, GRF);
        }
    }

    /// The four contact states as squares in the top-left corner, laid out as the feet are
    /// seen from above with the front up: FL FR over BL BR (green: stance, grey: swing).
    fn contact_panel(&mut self, contact: &[bool; NUM_FEET]) {
        let (size, gap, margin) = (14, 4, 10);
        self.canvas.rect(
            margin - 3,
            margin - 3,
            2 * size + gap + 6,
            2 * size + gap + 6,
            [40, 40, 40],
        );
        for (f, &on) in contact.iter().enumerate() {
            let (col, row) = (f % 2, f / 2);
            let c = if on { STANCE } else { SWING };
            self.canvas.rect(
                margin + col * (size + gap),
                margin + row * (size + gap),
                size,
                size,
                c,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadsim_scene::{GeometryRole, LinkGeometry, RobotLink};

    fn robot() -> RobotModel {
        let geom = |shape| LinkGeometry {
            role: GeometryRole::Collision,
            shape,
            pose_f_link: Pose::IDENTITY,
            color_rgba: None,
        };
        RobotModel {
            name: "box".into(),
            links: vec![RobotLink {
                name: "base".into(),
                parent: None,
                geometry: vec![geom(LinkShape::Box {
                    half_extents_m: [0.13, 0.055, 0.035],
                })],
            }],
        }
    }

    fn frame<'a>(poses: &'a [Pose], contact: [bool; 4]) -> StepFrame<'a> {
        let b = poses[0].translation_m;
        let foot = |dx: f64, dy: f64| [b[0] + dx, b[1] + dy, b[2] - 0.18];
        StepFrame {
            foot_pos_f_world: [
                foot(0.1, 0.09),
                foot(0.1, -0.09),
                foot(-0.1, 0.09),
                foot(-0.1, -0.09),
            ],
            grf_f_world_n: [[0.0, 0.0, 7.0]; 4],
            contact,
            base_height_m: 0.19,
            ..StepFrame::at_rest(poses)
        }
    }

    fn flat(_: f64, _: f64) -> f64 {
        0.0
    }

    fn count(px: &[u8], c: Rgb) -> usize {
        px.chunks_exact(3).filter(|p| *p == c).count()
    }

    #[test]
    fn the_same_step_gives_the_same_bytes_and_another_step_others() {
        let poses = [Pose::from_translation([0.0, 0.0, 0.19])];
        let ground = Ground {
            height_at: &flat,
            step_m: 0.1,
        };
        let mut r = Renderer::new(RenderOptions::default()).unwrap();
        let a = r
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .unwrap()
            .to_vec();
        assert_eq!(a.len(), 480 * 360 * 3);
        let mut fresh = Renderer::new(RenderOptions::default()).unwrap();
        let b = fresh
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .unwrap()
            .to_vec();
        assert_eq!(a, b);
        let moved = [Pose::from_translation([0.05, 0.0, 0.19])];
        let c = r
            .render(&robot(), &frame(&moved, [true; 4]), &ground)
            .unwrap()
            .to_vec();
        assert_ne!(a, c, "the ground passes under a moving robot");
    }

    #[test]
    fn overlays_show_contacts_and_forces() {
        let poses = [Pose::from_translation([0.0, 0.0, 0.19])];
        let ground = Ground {
            height_at: &flat,
            step_m: 0.1,
        };
        // The centre of the panel's square of foot f (FL FR over BL BR).
        let square = |px: &[u8], f: usize| {
            let (x, y) = (17 + 18 * (f % 2), 17 + 18 * (f / 2));
            let i = (y * 480 + x) * 3;
            [px[i], px[i + 1], px[i + 2]]
        };
        let mut r = Renderer::new(RenderOptions::default()).unwrap();
        let stance = r
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .unwrap()
            .to_vec();
        assert!(count(&stance, GRF) > 50, "GRF arrows drawn");
        assert!((0..4).all(|f| square(&stance, f) == STANCE));
        let swing = r
            .render(
                &robot(),
                &frame(&poses, [false, true, true, false]),
                &ground,
            )
            .unwrap();
        let seen: Vec<Rgb> = (0..4).map(|f| square(swing, f)).collect();
        assert_eq!(seen, [SWING, STANCE, STANCE, SWING]);
        let base_pixels = stance
            .chunks_exact(3)
            .filter(|p| p[0] > 150 && p[2] < 80 && p[1] < 150)
            .count();
        assert!(
            base_pixels > 500,
            "the orange base fills part of the picture: {base_pixels}"
        );
        let without = RenderOptions {
            grf_m_per_n: 0.0,
            ..RenderOptions::default()
        };
        let mut r = Renderer::new(without).unwrap();
        let px = r
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .unwrap();
        assert_eq!(count(px, GRF), 0, "no arrows of zero length");
    }

    #[test]
    fn bad_options_and_frames_are_named() {
        let e = Renderer::new(RenderOptions {
            width: 0,
            ..RenderOptions::default()
        })
        .err()
        .unwrap();
        assert_eq!(
            e.to_string(),
            "render size 0 × 360: each side must be 1 to 8192 pixels"
        );
        let e = Renderer::new(RenderOptions {
            fov_y_rad: f64::NAN,
            ..RenderOptions::default()
        })
        .err()
        .unwrap();
        assert!(
            e.to_string().starts_with("render option fov_y_rad = NaN"),
            "{e}"
        );
        let mut r = Renderer::new(RenderOptions::default()).unwrap();
        let poses = [Pose::IDENTITY, Pose::IDENTITY];
        let ground = Ground {
            height_at: &flat,
            step_m: 0.1,
        };
        let e = r
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .err()
            .unwrap();
        assert_eq!(e.to_string(), "the frame poses 2 links; the robot has 1");
    }

    #[test]
    fn png_round_trips_the_pixels() {
        let mut r = Renderer::new(RenderOptions {
            width: 64,
            height: 48,
            ..RenderOptions::default()
        })
        .unwrap();
        let poses = [Pose::from_translation([0.0, 0.0, 0.19])];
        let ground = Ground {
            height_at: &flat,
            step_m: 0.1,
        };
        let px = r
            .render(&robot(), &frame(&poses, [true; 4]), &ground)
            .unwrap()
            .to_vec();
        let bytes = r.png().unwrap();
        let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; dec.output_buffer_size()];
        let info = dec.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (64, 48));
        assert_eq!(&buf[..info.buffer_size()], &px[..]);
    }
}
