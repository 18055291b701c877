//! Writing output files safely: never a partial file, never over the input. The library
//! owns the one implementation ([`skinlod_gltf::write_atomic`], [`skinlod_gltf::Staged`]);
//! these names keep the CLI's call sites short.

pub use skinlod_gltf::{write_atomic, Staged};
