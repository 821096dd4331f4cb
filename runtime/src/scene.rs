//! The plain scene description the compiler hands to the engine.
//!
//! Everything here is in SI units and carries no syntax: names are kept only for messages and
//! outputs. The compiler (`dem-compiler`) builds a [`Scene`] from a checked case; the engine
//! never sees the case language.

use serde::{Deserialize, Serialize};

/// A vector in space, SI units.
pub type V3 = [f64; 3];

/// A complete, checked simulation description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The case name (`case NAME`).
    pub name: String,
    /// Gravitational acceleration, m/s².
    pub gravity: V3,
    /// Materials, indexed by [`MaterialId`].
    pub materials: Vec<Material>,
    /// Particle shapes, indexed by [`ShapeId`].
    pub shapes: Vec<Shape>,
    /// The simulation box.
    pub domain: Domain,
    /// Walls other than the box faces.
    pub walls: Vec<Wall>,
    /// Particle groups and how they are created.
    pub groups: Vec<Group>,
    /// Contact interactions, one per material pair that can touch.
    pub interactions: Vec<Interaction>,
    /// Fluid phase, if the case declares one.
    pub fluid: Option<Fluid>,
    /// Fluid–particle coupling, if the case declares one.
    pub coupling: Option<Coupling>,
    /// Time stepping, events and outputs.
    pub schedule: Schedule,
}

/// Index into [`Scene::materials`].
pub type MaterialId = usize;
/// Index into [`Scene::shapes`].
pub type ShapeId = usize;

/// Bulk material properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Name in the case, for messages.
    pub name: String,
    /// Density, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub young: f64,
    /// Poisson ratio, dimensionless, in [0, 0.5).
    pub poisson: f64,
    /// Yield stress for elastic–plastic laws, Pa, if given.
    pub yield_stress: Option<f64>,
}

/// A particle shape in its body frame (centred at the origin of the case's coordinates).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// Name in the case.
    pub name: String,
    /// Geometry.
    pub kind: ShapeKind,
}

/// Geometry of a particle shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ShapeKind {
    /// A sphere of the given radius, m.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A rigid union of spheres (multi-sphere clump); centres relative to the shape's origin.
    Clump {
        /// Member spheres.
        spheres: Vec<ClumpSphere>,
    },
    /// An ellipsoid with the given semi-axes along the body axes, m.
    Ellipsoid {
        /// Semi-axes a, b, c, m.
        semi_axes: V3,
    },
    /// A superquadric |x/a|^n2 + ... (review eq. 2): semi-axes and blockiness (n1, n2).
    Superquadric {
        /// Semi-axes a, b, c, m.
        semi_axes: V3,
        /// Blockiness exponents (n1, n2), each ≥ 2.
        blockiness: [f64; 2],
    },
    /// A convex polyhedron given by its vertices (the convex hull is taken), m.
    Polyhedron {
        /// Vertices in the body frame, m.
        vertices: Vec<V3>,
    },
    /// A multi-sphere approximation of another shape with N spheres.
    ClumpOf {
        /// The shape approximated.
        base: ShapeId,
        /// Number of spheres.
        spheres: u32,
    },
}

/// One sphere of a clump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClumpSphere {
    /// Centre relative to the clump's reference point, m.
    pub center: V3,
    /// Radius, m.
    pub radius: f64,
}

/// The simulation box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Domain {
    /// Lower corner, m.
    pub min: V3,
    /// Upper corner, m.
    pub max: V3,
    /// Periodic axes (x, y, z).
    pub periodic: [bool; 3],
    /// Material of the box faces, if the box is walled; faces along periodic axes have no wall.
    pub walls: Option<MaterialId>,
}

/// A wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Name in the case.
    pub name: String,
    /// Geometry.
    pub kind: WallKind,
    /// Material of the wall.
    pub material: MaterialId,
    /// Prescribed motion from the start (or from a `start` event).
    pub motion: Option<Motion>,
    /// Whether the motion starts at t = 0 (otherwise a schedule event starts it).
    pub moving_from_start: bool,
    /// Time at which the wall is removed, s (from the wall's `remove_at` or a schedule event).
    pub remove_at: Option<f64>,
}

/// Wall geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WallKind {
    /// An infinite plane through `point`; particles live on the side `normal` points to.
    Plane {
        /// A point on the plane, m.
        point: V3,
        /// Unit normal pointing into the particle side.
        normal: V3,
    },
    /// A finite cylinder (a drum): particles inside when `inside`, else outside.
    Cylinder {
        /// A point on the axis, m.
        center: V3,
        /// Unit axis direction.
        axis: V3,
        /// Radius, m.
        radius: f64,
        /// Length along the axis, centred on `center`, m (infinite if `None`).
        length: Option<f64>,
        /// Particles are inside the cylinder.
        inside: bool,
    },
    /// A triangle mesh read from an STL file (path resolved against the case's folder).
    Mesh {
        /// Path of the STL file.
        path: String,
        /// Scale applied to the file's coordinates to get metres.
        scale: f64,
    },
}

/// Prescribed rigid motion of a wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// Translation at constant velocity, m/s.
    Translate {
        /// Velocity, m/s.
        velocity: V3,
    },
    /// Rotation about an axis through `origin` at constant angular velocity.
    Rotate {
        /// A point on the axis, m.
        origin: V3,
        /// Unit axis.
        axis: V3,
        /// Angular speed, rad/s (right-handed about `axis`).
        omega: f64,
    },
}

/// A group of particles of one shape and material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// Name in the case.
    pub name: String,
    /// Shape of every particle in the group.
    pub shape: ShapeId,
    /// Material of every particle in the group.
    pub material: MaterialId,
    /// How the particles are created.
    pub placement: Placement,
    /// Initial translational velocity.
    pub velocity: VectorInit,
    /// Initial angular velocity, rad/s.
    pub angular_velocity: VectorInit,
    /// Initial orientation.
    pub orientation: OrientationInit,
}

/// How particles of a group are created.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Placement {
    /// Simple cubic lattice filling `region` x first, then y, then z, starting `margin` from
    /// the region's lower faces, until `count` particles are placed.
    Lattice {
        /// Region to fill, m.
        region: Aabb,
        /// Lattice spacing, m.
        spacing: f64,
        /// Distance of the first centres from the region's faces, m.
        margin: f64,
        /// Number of particles.
        count: u64,
    },
    /// Random non-overlapping placement inside `region` with a seeded generator.
    Random {
        /// Region, m.
        region: Aabb,
        /// Number of particles.
        count: u64,
        /// Seed.
        seed: u64,
    },
    /// Pouring: particles inserted at random non-overlapping positions in `region` at `rate`
    /// particles per second, from `start` until `count` are inserted.
    Pour {
        /// Insertion region, m.
        region: Aabb,
        /// Particles per second.
        rate: f64,
        /// Total to insert.
        count: u64,
        /// Start time, s.
        start: f64,
        /// Seed.
        seed: u64,
        /// Velocity given to inserted particles, m/s.
        velocity: V3,
    },
    /// Read from a text file: one particle per line, `x y z vx vy vz [wx wy wz]`, SI units.
    File {
        /// Path, resolved against the case's folder.
        path: String,
    },
}

/// An axis-aligned box, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lower corner.
    pub min: V3,
    /// Upper corner.
    pub max: V3,
}

/// Initial value of a per-particle vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VectorInit {
    /// The same value for every particle.
    Fixed(V3),
    /// Every component uniform in ±amplitude, from a seeded generator.
    Random {
        /// Amplitude.
        amplitude: f64,
        /// Seed.
        seed: u64,
    },
}

/// Initial orientation of the particles of a group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum OrientationInit {
    /// The same unit quaternion (w, x, y, z) for all.
    Fixed([f64; 4]),
    /// Uniformly random orientations from a seeded generator.
    Random {
        /// Seed.
        seed: u64,
    },
}

/// The contact interaction of one material pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interaction {
    /// The two materials (order as written; the interaction is symmetric).
    pub materials: [MaterialId; 2],
    /// Name of the contact law (a stdlib law or one declared in the case).
    pub law: String,
    /// The pair's parameters in SI units, by name (restitution, friction, the law's own …).
    pub params: Vec<(String, f64)>,
}

/// A fluid phase on a regular grid over the domain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fluid {
    /// Name in the case.
    pub name: String,
    /// Density, kg/m³.
    pub density: f64,
    /// Dynamic viscosity, Pa·s.
    pub viscosity: f64,
    /// Grid cells along x, y, z.
    pub cells: [u32; 3],
    /// Boundary conditions on the box faces.
    pub boundaries: Vec<FluidBoundary>,
}

/// A box face of the fluid grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Face {
    /// x = min.
    XMin,
    /// x = max.
    XMax,
    /// y = min.
    YMin,
    /// y = max.
    YMax,
    /// z = min.
    ZMin,
    /// z = max.
    ZMax,
}

/// A fluid boundary condition on one face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidBoundary {
    /// The face.
    pub face: Face,
    /// The condition.
    pub kind: FluidBoundaryKind,
}

/// Kinds of fluid boundary condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FluidBoundaryKind {
    /// Prescribed superficial velocity, m/s.
    Inlet {
        /// Velocity, m/s.
        velocity: V3,
    },
    /// Prescribed pressure, Pa.
    Outlet {
        /// Pressure, Pa.
        pressure: f64,
    },
    /// No-slip wall.
    Wall,
    /// Free-slip wall.
    Slip,
}

/// Form of the volume-averaged equations (Zhou et al. 2010; review §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CouplingForm {
    /// Model A: pressure gradient shared by both phases.
    ModelA,
    /// Model B: pressure gradient in the fluid phase only.
    ModelB,
}

/// How the local porosity is computed from the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PorosityMethod {
    /// The whole particle volume goes to the cell that holds its centre.
    Centre,
    /// The particle volume is divided between the cells it overlaps.
    Divided,
    /// Volume spread with a smoothing kernel over neighbouring cells.
    Smoothed,
}

/// Unresolved CFD–DEM coupling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    /// Form A or B.
    pub form: CouplingForm,
    /// Porosity method.
    pub porosity: PorosityMethod,
    /// Name of the drag law.
    pub drag: String,
    /// Name of the lift law, if any.
    pub lift: Option<String>,
    /// Fluid time step as a whole multiple of the particle time step.
    pub fluid_steps: u32,
}

/// Time stepping, events and outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// The particle time step.
    pub dt: TimeStep,
    /// Simulated end time, s (the sum of the `run` durations).
    pub end_time: f64,
    /// Events at given times, in time order.
    pub events: Vec<Event>,
    /// Periodic outputs.
    pub outputs: Vec<Output>,
}

/// The particle time step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// A safe fraction of the smallest critical time, chosen by the planner.
    Auto,
}

/// A scheduled event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulated time, s.
    pub time: f64,
    /// What happens.
    pub action: EventAction,
}

/// Actions of events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EventAction {
    /// Remove the wall with this index in [`Scene::walls`].
    RemoveWall(usize),
    /// Start the prescribed motion of the wall with this index.
    StartMotion(usize),
    /// Stop the motion of the wall with this index.
    StopMotion(usize),
}

/// A periodic output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Interval in simulated time, s.
    pub every: f64,
    /// What is written.
    pub kind: OutputKind,
}

/// Kinds of output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum OutputKind {
    /// VTK XML frames (`.vtu` per frame plus a `.pvd` series) with this path prefix.
    Vtk {
        /// Path prefix, relative to the output folder.
        path: String,
    },
    /// A CSV time series of named quantities.
    Record {
        /// Quantities (see [`RECORD_QUANTITIES`]).
        quantities: Vec<String>,
        /// CSV path, relative to the output folder.
        path: String,
    },
    /// A checkpoint from which `dem run --resume` continues.
    Checkpoint {
        /// Path prefix, relative to the output folder.
        path: String,
    },
}

/// Quantities a `record` output can name, with their units (for CSV headers and the checker).
pub const RECORD_QUANTITIES: &[(&str, &str)] = &[
    ("time", "s"),
    ("step", "1"),
    ("kinetic_energy", "J"),
    ("rotational_energy", "J"),
    ("potential_energy", "J"),
    ("contacts", "1"),
    ("particles", "1"),
    ("max_overlap_ratio", "1"),
    ("max_velocity", "m/s"),
    ("max_height", "m"),
    ("mean_height", "m"),
    ("mean_coordination", "1"),
    ("wall_force_z", "N"),
];
