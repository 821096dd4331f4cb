//! Assembles the contact laws of a scene for the runtime: for every interaction, its law is
//! lowered to IR with the pair's parameters folded in, optimised, and compiled — by the JIT
//! into machine code (the default) or into an interpreter program (`--laws interp`).
//!
//! All kernels of a scene are compiled into one module, so a scene pays the JIT's set-up cost
//! once.

use crate::interp::Program;
use crate::ir::{lower, param_layout, LawIr, Params, Stats};
use crate::laws::{CheckedLaw, LawKind};
use dem_runtime::law::{ContactLaw, Kernel};
use dem_runtime::scene::Scene;
use std::sync::Arc;
use std::time::Instant;

/// How laws are executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawEngine {
    /// Cranelift machine code (the default).
    Jit,
    /// The IR interpreter (for debugging; the oracle of the JIT).
    Interp,
}

/// Whether the pair's parameters are folded into the code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Specialise {
    /// One kernel per interaction, its parameters and effective moduli constants (the
    /// default).
    PerPair,
    /// Parameters read from the block at run time.
    Generic,
}

/// What was built for one interaction.
#[derive(Debug, Clone)]
pub struct LawInfo {
    /// Law name.
    pub law: String,
    /// The two material names.
    pub materials: [String; 2],
    /// Graph nodes after optimisation, and how many of them are live.
    pub nodes: usize,
    /// Live nodes (what the kernel evaluates).
    pub live: usize,
    /// What the optimiser did.
    pub stats: Stats,
    /// Per-contact state columns (0: no history kept).
    pub state_columns: usize,
    /// Whether the law sets a rolling torque.
    pub rolling_torque: bool,
    /// Whether the law sets both the normal and the tangential force.
    pub writes_forces: bool,
    /// Whether the law reads `overlap_volume` or `contact_area`.
    pub reads_volume: bool,
    /// Whether the law reads `young_eff` (the automatic time step assumes Hertz contacts of
    /// the materials' moduli).
    pub reads_young: bool,
}

/// The contact laws of a scene, with what was built and how long it took.
#[derive(Debug, Clone)]
pub struct Assembled {
    /// One law per interaction, in the scene's order.
    pub laws: Vec<ContactLaw>,
    /// One entry per interaction.
    pub info: Vec<LawInfo>,
    /// Time spent lowering and optimising, µs.
    pub lower_us: f64,
    /// Time spent generating code, µs.
    pub codegen_us: f64,
}

/// A law could not be prepared.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssembleError {
    /// The interaction names a law that was not checked with the case.
    #[error("pair {a} ~ {b}: law `{law}` is not known")]
    Unknown {
        /// First material.
        a: String,
        /// Second material.
        b: String,
        /// Law name.
        law: String,
    },
    /// The law is not a contact law.
    #[error("pair {a} ~ {b}: law `{law}` is a {kind} law, not a contact law")]
    Kind {
        /// First material.
        a: String,
        /// Second material.
        b: String,
        /// Law name.
        law: String,
        /// Its kind.
        kind: &'static str,
    },
    /// The pair lacks a parameter the law reads.
    #[error("pair {a} ~ {b}: law `{law}` needs `{param}`")]
    Missing {
        /// First material.
        a: String,
        /// Second material.
        b: String,
        /// Law name.
        law: String,
        /// The parameter.
        param: String,
    },
    /// Lowering failed.
    #[error(transparent)]
    Lower(#[from] crate::ir::LowerError),
    /// Code generation failed.
    #[error(transparent)]
    Jit(#[from] crate::jit::JitError),
}

/// The parameter block of `law` for interaction `i`, in the order of [`param_layout`]; `Err`
/// names a parameter the pair does not set.
pub fn param_block(
    law: &CheckedLaw,
    i: &dem_runtime::scene::Interaction,
) -> Result<Vec<f64>, String> {
    param_layout(law)
        .into_iter()
        .map(|name| {
            i.params
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| *v)
                .ok_or(name)
        })
        .collect()
}

/// Prepares the contact law of every interaction of `scene`; `laws` are the checked laws of
/// the case (stdlib laws it uses included).
pub fn assemble(
    scene: &Scene,
    laws: &[CheckedLaw],
    engine: LawEngine,
    specialise: Specialise,
) -> Result<Assembled, AssembleError> {
    let t0 = Instant::now();
    let mut irs: Vec<LawIr> = vec![];
    let mut blocks: Vec<Vec<f64>> = vec![];
    let mut info = vec![];
    for i in &scene.interactions {
        let a = scene
            .materials
            .get(i.materials[0])
            .map(|m| m.name.clone())
            .unwrap_or_default();
        let b = scene
            .materials
            .get(i.materials[1])
            .map(|m| m.name.clone())
            .unwrap_or_default();
        let Some(law) = laws.iter().find(|l| l.name == i.law) else {
            return Err(AssembleError::Unknown {
                a,
                b,
                law: i.law.clone(),
            });
        };
        if law.kind != LawKind::Contact {
            return Err(AssembleError::Kind {
                a,
                b,
                law: i.law.clone(),
                kind: law.kind.name(),
            });
        }
        let block = match param_block(law, i) {
            Ok(b) => b,
            Err(param) => {
                return Err(AssembleError::Missing {
                    a,
                    b,
                    law: i.law.clone(),
                    param,
                })
            }
        };
        let moduli = match (
            scene.materials.get(i.materials[0]),
            scene.materials.get(i.materials[1]),
        ) {
            (Some(ma), Some(mb)) => Some(dem_runtime::contact::effective_moduli(
                ma.young, ma.poisson, mb.young, mb.poisson,
            )),
            _ => None,
        };
        let ir = lower(
            law,
            match (specialise, moduli) {
                (Specialise::PerPair, Some(moduli)) => Params::Pair {
                    params: &block,
                    moduli,
                },
                (Specialise::PerPair, None) => Params::Fixed(&block),
                (Specialise::Generic, _) => Params::Block,
            },
        )?;
        info.push(LawInfo {
            law: law.name.clone(),
            materials: [a, b],
            nodes: ir.graph.nodes.len(),
            live: ir.live.len(),
            stats: ir.graph.stats,
            state_columns: ir.states.len(),
            rolling_torque: law.writes.contains("rolling_torque"),
            writes_forces: law.writes.contains("normal_force")
                && law.writes.contains("tangential_force"),
            reads_volume: reads_volume(law),
            reads_young: law.reads.contains("young_eff"),
        });
        irs.push(ir);
        blocks.push(block);
    }
    let lower_us = t0.elapsed().as_secs_f64() * 1e6;
    let t1 = Instant::now();
    let mut out = vec![];
    match engine {
        LawEngine::Jit => {
            let refs: Vec<&LawIr> = irs.iter().collect();
            let compiled = if refs.is_empty() {
                None
            } else {
                Some(crate::jit::compile(&refs)?)
            };
            if let Some(c) = compiled {
                for (k, ir) in irs.iter().enumerate() {
                    out.push(contact_law(
                        ir,
                        Kernel::Compiled(c.kernels[k]),
                        blocks[k].clone(),
                        Some(c.code.clone()),
                        &info[k],
                    ));
                }
            }
        }
        LawEngine::Interp => {
            for (k, ir) in irs.iter().enumerate() {
                let p = Arc::new(Program::new(ir));
                out.push(contact_law(
                    ir,
                    Kernel::Interpreted(p),
                    blocks[k].clone(),
                    None,
                    &info[k],
                ));
            }
        }
    }
    Ok(Assembled {
        laws: out,
        info,
        lower_us,
        codegen_us: t1.elapsed().as_secs_f64() * 1e6,
    })
}

/// Whether a contact law reads the overlap volume or the contact area (the engine computes
/// them, and turns a polyhedron pair's normal, only for such a law).
pub fn reads_volume(law: &CheckedLaw) -> bool {
    VOLUME_INPUTS.iter().any(|n| law.reads.contains(*n))
}

/// The contact inputs that exist only for shapes with an overlap volume.
pub const VOLUME_INPUTS: [&str; 2] = ["overlap_volume", "contact_area"];

fn contact_law(
    ir: &LawIr,
    kernel: Kernel,
    params: Vec<f64>,
    keep: Option<Arc<crate::jit::Code>>,
    info: &LawInfo,
) -> ContactLaw {
    let engine = match kernel {
        Kernel::Compiled(_) => "jit",
        Kernel::Interpreted(_) => "interp",
    };
    ContactLaw {
        name: format!("{} ({engine})", ir.name),
        kernel,
        params,
        state_init: ir.states.iter().map(|(_, v)| *v).collect(),
        has_rolling_torque: info.rolling_torque,
        writes_forces: info.writes_forces,
        reads_volume: info.reads_volume,
        keep_alive: keep.map(|k| k as Arc<dyn Send + Sync>),
    }
}
