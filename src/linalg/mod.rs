//! Linear algebra in safe Rust, below both the discretisation and the SUNDIALS wrapper: the
//! fixed-bandwidth band LU ([`BandLu`]) that IDA's and CVODE's Newton solves use (through
//! [`crate::sundials::linsol`]) and that the eliminated Newton solve of
//! [`crate::discretisation::velocity_elimination`] uses directly.

pub mod band_lu;

pub use band_lu::BandLu;
