//! A built terrain as the plain-data triangle mesh that recordings and the software renderer
//! draw (`quadsim_scene::TerrainMesh`), in `f_world`, metres.

use crate::terrain::{HeightGrid, TerrainModel};
use quadsim_scene::TerrainMesh;
use shared_types::scenario::Terrain;

/// A built terrain as a mesh over the rectangle `[x0, x1] × [y0, y1]` (m, world), clipped to
/// the heightfield's extent when it has one.
pub fn terrain_mesh(model: &TerrainModel, x_m: [f64; 2], y_m: [f64; 2]) -> TerrainMesh {
    match (&model.terrain, &model.grid) {
        // For `Ref9` the grid is the top surface of its overlaid fields and the plane.
        (
            Terrain::Rough { .. } | Terrain::Slope | Terrain::Blocks { .. } | Terrain::Ref9 { .. },
            Some(g),
        ) => grid_mesh(g, x_m, y_m).unwrap_or_else(|| TerrainMesh::incline(x_m, y_m, 0.0)),
        (Terrain::Incline { slope_rad }, _) => TerrainMesh::incline(x_m, y_m, *slope_rad),
        // `build` gives every heightfield terrain its grid.
        (
            Terrain::Flat
            | Terrain::Rough { .. }
            | Terrain::Slope
            | Terrain::Blocks { .. }
            | Terrain::Ref9 { .. },
            _,
        ) => TerrainMesh::incline(x_m, y_m, 0.0),
    }
}

/// The part of a height grid that covers `[x0, x1] × [y0, y1]` (one cell more on each side).
fn grid_mesh(g: &HeightGrid, x_m: [f64; 2], y_m: [f64; 2]) -> Option<TerrainMesh> {
    let index = |v: f64, v0: f64, n: usize| ((v - v0) / g.step_m).clamp(0.0, (n - 1) as f64);
    let ix0 = index(x_m[0], g.x0_m, g.nx).floor() as usize;
    let ix1 = index(x_m[1], g.x0_m, g.nx).ceil() as usize;
    let iy0 = index(y_m[0], g.y0_m, g.ny).floor() as usize;
    let iy1 = index(y_m[1], g.y0_m, g.ny).ceil() as usize;
    let (nx, ny) = (ix1.checked_sub(ix0)? + 1, iy1.checked_sub(iy0)? + 1);
    let heights: Vec<f64> = (iy0..=iy1)
        .flat_map(|iy| (ix0..=ix1).map(move |ix| g.heights_m[iy * g.nx + ix]))
        .collect();
    TerrainMesh::from_height_grid(
        [
            g.x0_m + ix0 as f64 * g.step_m,
            g.y0_m + iy0 as f64 * g.step_m,
        ],
        [g.step_m, g.step_m],
        nx,
        ny,
        &heights,
    )
}
