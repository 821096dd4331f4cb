#[test]
fn scratch() {
    let Ok(path) = std::env::var("SCR") else { return };
    let src = std::fs::read_to_string(&path).unwrap();
    match dem_grammar::parse(&src) { Ok(_) => println!("OK"), Err(d) => println!("{} {:?} at {:?} labels={:?} help={:?}", d.code, d.message, &src[d.span().start..d.span().end], d.labels, d.help) }
}
