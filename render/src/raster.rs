//! The canvas: RGB pixels and a depth buffer; z-buffered flat-coloured triangles, overlay lines
//! and rectangles.

use crate::camera::{Camera, Vec3, NEAR_M};

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// Pixels (row-major RGB8, row 0 at the top) and the depth of each (m along the view axis).
pub(crate) struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    depth: Vec<f64>,
}

impl Canvas {
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            rgb: vec![0; width * height * 3],
            depth: vec![f64::INFINITY; width * height],
        }
    }

    /// Paints the background: a vertical gradient from `top` to `bottom`, depth at infinity.
    pub fn clear(&mut self, top: Rgb, bottom: Rgb) {
        let h = self.height.max(2) - 1;
        for y in 0..self.height {
            let t = y as f64 / h as f64;
            let c: Rgb = std::array::from_fn(|i| {
                (f64::from(top[i]) + (f64::from(bottom[i]) - f64::from(top[i])) * t).round() as u8
            });
            for px in self.rgb[y * self.width * 3..(y + 1) * self.width * 3].chunks_exact_mut(3) {
                px.copy_from_slice(&c);
            }
        }
        self.depth.fill(f64::INFINITY);
    }

    fn put(&mut self, x: usize, y: usize, c: Rgb) {
        let i = (y * self.width + x) * 3;
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    /// A world triangle in one colour, clipped at the near plane, depth-tested.
    pub fn triangle(&mut self, cam: &Camera, tri: [Vec3; 3], c: Rgb) {
        let v = tri.map(|p| cam.view_of(p));
        let inside = v.map(|p| p[2] >= NEAR_M);
        match inside.iter().filter(|&&i| i).count() {
            0 => {}
            3 => self.fill(
                cam.project_view(v[0]),
                cam.project_view(v[1]),
                cam.project_view(v[2]),
                c,
            ),
            _ => {
                // Sutherland–Hodgman against the near plane: at most a quad.
                let mut poly = [[0.0; 3]; 4];
                let mut n = 0;
                for i in 0..3 {
                    let (a, b) = (v[i], v[(i + 1) % 3]);
                    let (ia, ib) = (inside[i], inside[(i + 1) % 3]);
                    if ia {
                        poly[n] = a;
                        n += 1;
                    }
                    if ia != ib {
                        let t = (NEAR_M - a[2]) / (b[2] - a[2]);
                        poly[n] = [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, NEAR_M];
                        n += 1;
                    }
                }
                let p = poly.map(|q| cam.project_view(q));
                for k in 1..n - 1 {
                    self.fill(p[0], p[k], p[k + 1], c);
                }
            }
        }
    }

    /// Fills a screen triangle (pixel x, y, depth), testing pixel centres; depth is
    /// interpolated as 1/depth, which is linear on the screen.
    fn fill(&mut self, a: Vec3, b: Vec3, c: Vec3, col: Rgb) {
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area == 0.0 || !area.is_finite() {
            return;
        }
        let (w, h) = (self.width as f64, self.height as f64);
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0);
        let x1 = a[0].max(b[0]).max(c[0]).ceil().min(w);
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0);
        let y1 = a[1].max(b[1]).max(c[1]).ceil().min(h);
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        let inv = [1.0 / a[2], 1.0 / b[2], 1.0 / c[2]];
        let edge = |p: Vec3, q: Vec3, x: f64, y: f64| {
            (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0])
        };
        for py in y0 as usize..y1 as usize {
            let y = py as f64 + 0.5;
            for px in x0 as usize..x1 as usize {
                let x = px as f64 + 0.5;
                let (wa, wb, wc) = (
                    edge(b, c, x, y) / area,
                    edge(c, a, x, y) / area,
                    edge(a, b, x, y) / area,
                );
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let depth = 1.0 / (wa * inv[0] + wb * inv[1] + wc * inv[2]);
                let i = py * self.width + px;
                if depth < self.depth[i] {
                    self.depth[i] = depth;
                    self.put(px, py, col);
                }
            }
        }
    }

    /// A line `width_px` wide between two pixel positions, over everything (no depth test).
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width_px: f64, c: Rgb) {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        let r = width_px / 2.0;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
            let (lx, hx) = ((x - r).round() as i64, (x + r).round() as i64);
            let (ly, hy) = ((y - r).round() as i64, (y + r).round() as i64);
            for py in ly.max(0)..hy.min(self.height as i64) {
                for px in lx.max(0)..hx.min(self.width as i64) {
                    self.put(px as usize, py as usize, c);
                }
            }
        }
    }

    /// A filled axis-aligned rectangle over everything, clipped to the canvas.
    pub fn rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: Rgb) {
        for py in y.min(self.height)..(y + h).min(self.height) {
            for px in x.min(self.width)..(x + w).min(self.width) {
                self.put(px, py, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearer_triangle_wins_whatever_the_drawing_order() {
        let cam = Camera::look_at([0.0, 0.0, 1.0], [0.0, 0.1, 0.0], 1.0, 40, 30);
        let near = [[-1.0, -1.0, 0.2], [1.0, -1.0, 0.2], [0.0, 1.0, 0.2]];
        let far = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]];
        let (red, blue) = ([255, 0, 0], [0, 0, 255]);
        let centre = |cv: &Canvas| {
            let i = (15 * 40 + 20) * 3;
            [cv.rgb[i], cv.rgb[i + 1], cv.rgb[i + 2]]
        };
        for order in [[near, far], [far, near]] {
            let mut cv = Canvas::new(40, 30);
            cv.clear([0; 3], [0; 3]);
            cv.triangle(&cam, order[0], if order[0] == near { red } else { blue });
            cv.triangle(&cam, order[1], if order[1] == near { red } else { blue });
            assert_eq!(centre(&cv), red);
        }
    }

    #[test]
    fn a_triangle_through_the_near_plane_is_clipped_not_dropped() {
        let cam = Camera::look_at([0.0, 0.0, 0.1], [1.0, 0.0, 0.0], 1.2, 40, 30);
        // The ground from behind the eye to 3 m ahead of it.
        let tri = [[-1.0, -2.0, 0.0], [3.0, 0.0, 0.0], [-1.0, 2.0, 0.0]];
        let mut cv = Canvas::new(40, 30);
        cv.clear([0; 3], [0; 3]);
        cv.triangle(&cam, tri, [9, 9, 9]);
        assert!(cv.rgb.chunks(3).filter(|p| p == &[9, 9, 9]).count() > 100);
    }
}
