#[test]
fn smoke() {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../cases/settle.dem")).unwrap();
    match dem_grammar::parse(&src) {
        Ok(f) => println!("{:#?}", f.items.len()),
        Err(d) => panic!("{}", d.render("settle.dem", &src, false)),
    }
    let law = r#"
law spring_dashpot(k: N/m = 1e4 N/m, e = 0.5) for contact {
    let zeta = -ln(e) / sqrt(pi^2 + ln(e)^2)
    let c = 2 * zeta * sqrt(k * reduced_mass)
    normal_force = k * overlap + c * overlap_rate            // N, along the normal
}
law hertz_mindlin for contact {
    state shear: Vec3 m = 0
    let a  = sqrt(reduced_radius * overlap)
    normal_force = max(0 N, 2/3 * a * overlap + -a^2 * overlap_rate)
    if norm(ft) > cap { ft = cap * unit(ft); shear = -(ft + gt * tangential_velocity) / st }
    else if x < 1 m { y = 2 } else { z = 3 }
    tangential_force = ft
}
law schiller_naumann for drag {
    drag_coefficient = if reynolds < 1000 { 24 / reynolds * (1 + 0.15 * reynolds^0.687) } else { 0.44 }
}
shape rice   = clump { sphere { center = (-0.6, 0, 0) mm, radius = 0.5 mm },
                       sphere { center = ( 0.6, 0, 0) mm, radius = 0.5 mm } }
shape grain12 = clump_of(grain, spheres = 12)
fluid air {
    density = 1.2 kg/m^3, viscosity = 1.8e-5 Pa*s, cells = (12, 12, 60)
    inlet z_min { velocity = (0, 0, 1.5) m/s }
    outlet z_max { pressure = 0 Pa }
}
coupling unresolved { fluid = air, form = model_b, porosity = divided, drag = di_felice,
                      fluid_dt = 50 * dt }
schedule { at 0.1 s: remove gate, start drum
  every 1 ms: record a, b, c -> "x.csv", checkpoint "ck" }
"#;
    match dem_grammar::parse(law) {
        Ok(f) => println!("{:#?}", f),
        Err(d) => panic!("{}", d.render("law.dem", law, false)),
    }
}

#[test]
fn fmt_smoke() {
    for f in ["/../cases/settle.dem"] {
        let src = std::fs::read_to_string(format!("{}{}", env!("CARGO_MANIFEST_DIR"), f)).unwrap();
        let out = dem_grammar::format(&src).unwrap();
        println!("{out}");
        let again = dem_grammar::format(&out).unwrap();
        assert_eq!(out, again);
    }
}
