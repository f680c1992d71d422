#![doc = include_str!("../README.md")]
//!
//! # Library layout
//!
//! Modules in pipeline order: [`manifold`] (Riemannian maps), [`coords`] (candidate coordinate
//! systems), [`stats`] (Riemannian Gaussians), [`select`] (coordinate-system selection), [`robot`]
//! (kinematics), and at the edge [`ingest`] (tables). Errors are [`Error`].

pub mod coords;
pub mod error;
pub mod ingest;
pub mod manifold;
pub mod report;
pub mod rng;
pub mod robot;
pub mod select;
pub mod stats;
pub mod store;

pub use error::{Error, Result};
