//! The settings of the workspace's property tests (included by path from each crate's fuzz
//! tests): a fixed seed so that CI is reproducible, and knobs for longer random campaigns.

/// Cases per run: `default` unless `DEM_FUZZ_CASES=N` asks for a longer campaign.
pub fn fuzz_cases(default: u32) -> u32 {
    std::env::var("DEM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A fixed seed so that CI is reproducible; `DEM_FUZZ_RANDOM=1` draws a fresh one.
pub fn fuzz_seed() -> proptest::test_runner::RngSeed {
    if std::env::var_os("DEM_FUZZ_RANDOM").is_some() {
        proptest::test_runner::RngSeed::Random
    } else {
        proptest::test_runner::RngSeed::Fixed(0x5eed_d3a1)
    }
}
