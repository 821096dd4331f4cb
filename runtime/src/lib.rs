//! The dem runtime: the engine that executes a [`scene::Scene`] with contact laws called
//! through the C ABI of [`law`].
//!
//! The runtime knows nothing of the case language; `dem-compiler` builds the scene and the
//! compiled laws. The entry point is [`engine::Simulation`].

pub mod checkpoint;
pub mod contact;
pub mod engine;
pub mod error;
pub mod exact;
pub mod forces;
pub mod geometry;
pub mod grid;
pub mod integrate;
pub(crate) mod lanes;
pub mod law;
pub mod math;
pub mod mesh;
pub mod monitor;
pub mod output;
pub mod packing;
pub mod particles;
pub mod placement;
pub mod reference;
pub mod rng;
pub mod scene;
pub mod shapes;
pub mod timers;
pub mod walls;

pub use engine::{Progress, RunOptions, RunSummary, Simulation, Stats};
pub use error::RuntimeError;
