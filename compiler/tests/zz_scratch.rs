#[test]
fn scratch() {
    let Ok(path) = std::env::var("SCR") else { return };
    let src = std::fs::read(&path).unwrap();
    let c = dem_compiler::check_source(&src, &dem_compiler::Options { base_dir: Some("/tmp/scr".into()), overrides: std::env::var("SET").ok().map(|s| { let (a,b) = s.split_once('=').unwrap(); vec![(a.to_string(), b.to_string())] }).unwrap_or_default() });
    let s = String::from_utf8_lossy(&src);
    for d in &c.diagnostics {
        let sp = d.span();
        println!("{} {:?} | {:?} | help={:?}", d.code, d.message, s.get(sp.start..sp.end), d.help);
    }
    for (t, d) in &c.override_diagnostics {
        let sp = d.span();
        println!("OVR {} {:?} | {:?} | help={:?}", d.code, d.message, t.get(sp.start..sp.end), d.help);
    }
    println!("scene: {}", c.scene.is_some());
}
