//! Critical time steps of a scene and the `dt = auto` choice.
//!
//! The Rayleigh time T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) (Li, Xu & Thornton 2005; the check
//! LIGGGHTS `fix check/timestep/gran` makes) bounds the explicit step of a Hertzian contact.

use dem_runtime::scene::{Scene, ShapeKind};

/// Fraction of the smallest Rayleigh time that `dt = auto` takes. LIGGGHTS warns above 20 %;
/// Yade's Chung & Ooi scripts use 1 %; 10 % keeps Hertz contacts resolved by ≥ 10 steps at
/// the impact speeds of settling and flowing granular scenes.
pub const AUTO_FRACTION: f64 = 0.1;

/// The Rayleigh time of a sphere of radius `r`, density `rho`, Young's modulus `young`,
/// Poisson ratio `nu`.
pub fn rayleigh_time(r: f64, rho: f64, young: f64, nu: f64) -> f64 {
    let g = young / (2.0 * (1.0 + nu));
    std::f64::consts::PI * r * (rho / g).sqrt() / (0.1631 * nu + 0.8766)
}

/// The smallest contact radius of a shape (a sphere's radius, a clump's smallest sphere, an
/// ellipsoid's smallest semi-axis, a polyhedron's inradius).
pub fn smallest_radius(scene: &Scene, shape: usize) -> f64 {
    match scene.shapes.get(shape).map(|s| &s.kind) {
        Some(ShapeKind::Sphere { radius }) => *radius,
        Some(ShapeKind::Clump { spheres }) => spheres
            .iter()
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min),
        Some(ShapeKind::Ellipsoid { semi_axes } | ShapeKind::Superquadric { semi_axes, .. }) => {
            semi_axes.iter().copied().fold(f64::INFINITY, f64::min)
        }
        // The engine's inradius about the volume's centroid, as an ellipsoid gives its
        // smallest semi-axis (a cube's half side, not its corners' distance).
        Some(ShapeKind::Polyhedron { vertices }) => {
            dem_runtime::shapes::ShapeInfo::polyhedron("", vertices)
                .ok()
                .and_then(|info| info.poly)
                .map_or(f64::INFINITY, |p| p.inradius)
        }
        // A multi-sphere stand-in is at least as fine as its base's smallest feature.
        Some(ShapeKind::ClumpOf { base, spheres }) => {
            smallest_radius(scene, *base) / (*spheres as f64).cbrt().max(1.0)
        }
        None => f64::INFINITY,
    }
}

/// The smallest Rayleigh time over the particle groups of a scene, with the group's name.
pub fn min_rayleigh(scene: &Scene) -> Option<(f64, String)> {
    scene
        .groups
        .iter()
        .filter_map(|g| {
            let m = scene.materials.get(g.material)?;
            let r = smallest_radius(scene, g.shape);
            r.is_finite().then(|| {
                (
                    rayleigh_time(r, m.density, m.young, m.poisson),
                    g.name.clone(),
                )
            })
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The step `dt = auto` chooses: the smaller of [`AUTO_FRACTION`] of the smallest Rayleigh
/// time and a fraction of the smallest Hertz contact time at the expected impact speed (see
/// [`crate::plan::auto_dt`]).
pub fn auto_dt(scene: &Scene) -> Option<f64> {
    crate::plan::auto_dt(scene)
}
