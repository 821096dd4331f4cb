//! Law outputs through the engine: a law that sets no tangential force exerts none, even on
//! a thread whose scratch columns hold another law's tangential forces from the chunk before
//! (the engine zeroes the outputs a law leaves unset, and only those).

use dem_compiler::kernels::{assemble, LawEngine, Specialise};
use dem_compiler::{check_source, Options};
use dem_runtime::math::Vec3;

const CASE: &str = r#"case outputs
gravity = (0, 0, -9.81) m/s^2
material grit { density = 2500 kg/m^3, young = 5 MPa, poisson = 0.3 }
material slick { density = 2500 kg/m^3, young = 5 MPa, poisson = 0.3 }
law push(k: N/m = 1e3 N/m) for contact {
    normal_force = max(0 N, k * overlap)
}
pair grit ~ grit { law = hertz_mindlin, restitution = 0.5, friction = 0.5 }
pair slick ~ grit { law = push, k = 10 N/m }
pair slick ~ slick { law = push, k = 10 N/m }
shape bead = sphere { radius = 1 mm }
domain box { min = (0, 0, 0) mm, max = (60, 60, 30) mm, walls = grit }
particles pile {
    shape = bead
    material = grit
    random { count = 40, region = box { min = (0, 0, 1.1) mm, max = (20, 20, 4) mm }, seed = 5 }
    velocity = random { amplitude = 1 m/s, seed = 6 }
}
particles puck {
    shape = bead
    material = slick
    random { count = 1, region = box { min = (40, 40, 2) mm, max = (50, 50, 8) mm }, seed = 7 }
}
schedule {
    dt = 2 us
    run 10 ms
}
"#;

/// The puck slides on the floor under the normal-only law `push` while the pile's Hertz–
/// Mindlin contacts (interaction 0, evaluated first on the same thread) carry tangential
/// forces: its horizontal velocity stays exactly what it was, and it never spins. Exact, as
/// the floor's normal is (0, 0, 1): a normal force has no x or y component, and its lever
/// is parallel to it.
#[test]
fn a_law_without_tangential_force_exerts_none() {
    let c = check_source(CASE.as_bytes(), &Options::default());
    assert!(!c.has_errors(), "{:?}", c.diagnostics);
    let scene = c.scene.expect("a scene");
    let laws = assemble(&scene, &c.laws, LawEngine::Jit, Specialise::PerPair)
        .expect("laws")
        .laws;
    let names: Vec<(&str, bool)> = laws
        .iter()
        .map(|l| (l.name.as_str(), l.writes_forces))
        .collect();
    assert_eq!(
        names,
        [
            ("hertz_mindlin (jit)", true),
            ("push (jit)", false),
            ("push (jit)", false)
        ],
        "the interactions' laws and whether each sets both forces"
    );
    let mut sim =
        dem_runtime::Simulation::new(&scene, laws, 2e-6, std::path::Path::new("")).expect("builds");
    let puck = sim
        .particles()
        .group
        .iter()
        .position(|&g| sim.group_names()[g as usize] == "puck")
        .expect("the puck");
    let v0 = Vec3::new(0.1, 0.0, 0.0);
    // Resting on the floor: k δ = m g at δ = 10 µm.
    sim.set_particle_state(puck, Vec3::new(0.04, 0.04, 0.99e-3), v0, Vec3::ZERO)
        .expect("state");
    let mut pile_tangential = 0usize;
    for _ in 0..3000 {
        sim.step().expect("steps");
        pile_tangential += sim
            .contacts()
            .iter()
            .filter(|c| c.tangential_velocity.norm2() > 0.0)
            .count();
    }
    assert!(pile_tangential > 0, "the pile had no sliding contact");
    let p = sim.particles();
    assert!(p.pos[puck].z < 1e-3, "the puck left the floor");
    assert_eq!(p.vel[puck].x, v0.x, "tangential force on the puck");
    assert_eq!(p.vel[puck].y, 0.0, "tangential force on the puck");
    assert_eq!(p.omega[puck], Vec3::ZERO, "torque on the puck");
}
