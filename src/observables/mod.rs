//! What a physicist reads off a run: interface height, delay time, regimes, mass.

pub mod compaction;
pub mod interface;
pub mod regimes;
pub mod trajectory;

pub use compaction::{fit_compaction, CompactionFit};
pub use interface::{h_at, interface_height, scaled_height};
pub use regimes::{detect_linear_regime, LinearRegime};
pub use trajectory::{MaterialCells, Snapshot, Trajectory};
