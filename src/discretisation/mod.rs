//! Staggered finite volumes (docs/model.md, "Discretisation"): phi in N cells, v_c on the N+1 faces
//! (zero on both walls), one tridiagonal velocity solve per evaluation, upwind fluxes.

pub mod column;
pub mod conservative_dq;
pub mod grid;
pub mod jacobian;
pub mod material;
pub mod reconstructed_dae;
pub mod stability;
pub mod state;
pub mod tangent;
pub mod transport;
pub mod velocity;
pub mod velocity_elimination;
pub mod volume_balance;

pub use column::Column;
pub use conservative_dq::ConservativeBandDq;
pub use grid::Grid;
pub use state::{check_state, StateError};
pub use transport::{Limiter, Transport, TransportKind};
pub use velocity::VelocitySolver;
