//! proxybuild: building shells + text recipes → structured, editable 3D buildings.
//!
//! The pipeline is a chain of pure stages; see `ARCHITECTURE.md`: shell loading ([`shell`]),
//! the face–edge graph ([`graph`]), the proxy encoder ([`proxy`]), recipes ([`recipe`]),
//! attributes ([`attrs`]), the asset library ([`library`]) and instantiation ([`instantiate`]).

pub mod attrs;
pub mod colour;
pub mod daemon;
pub mod dataset;
pub mod engine;
pub mod error;
pub mod fault;
pub mod geom;
pub mod graph;
pub mod inspect;
pub mod instantiate;
pub mod io;
pub mod library;
pub mod lsp;
pub mod num;
pub mod params;
pub mod proxy;
pub mod recipe;
pub mod render;
pub mod roles;
pub mod shell;
pub mod soak;
pub mod span;

pub use error::{LoadError, LoadErrorKind, Location};
