//! proxybuild: building shells + text recipes → structured, editable 3D buildings.
//!
//! The pipeline is a chain of pure stages; see `ARCHITECTURE.md`: shell loading ([`shell`]),
//! the face–edge graph ([`graph`]), the proxy encoder ([`proxy`]), recipes ([`recipe`]),
//! attributes ([`attrs`]), the asset library ([`library`]) and instantiation ([`instantiate`]).

pub mod error;
pub mod geom;
pub mod graph;
pub mod inspect;
pub mod io;
pub mod params;
pub mod attrs;
pub mod instantiate;
pub mod library;
pub mod lsp;
pub mod dataset;
pub mod daemon;
pub mod engine;
pub mod proxy;
pub mod render;
pub mod roles;
pub mod shell;
pub mod span;
pub mod recipe;

pub use error::{LoadError, LoadErrorKind, Location};
