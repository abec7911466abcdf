//! Labelled shells for training and evaluation: the procedural building generator, the facade
//! partitioner it uses, and the dataset writer with its card.

pub mod facade;

pub mod labelled;
