//! The names of the transport choices (`--transport`, `--limiter`), declared here so that
//! [`super::Params`] can hold them; their numerics live in [`crate::discretisation::transport`],
//! their command-line values (clap's `ValueEnum`) in [`crate::cli::args`].

use serde::{Deserialize, Serialize};

/// The slope limiter of the MUSCL reconstruction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Limiter {
    /// minmod(a, b): the most diffusive TVD limiter.
    Minmod,
    /// van Leer's harmonic mean 2ab/(a + b).
    #[default]
    VanLeer,
    /// Monotonized central: minmod(2a, (a + b)/2, 2b).
    Mc,
    /// Roe's superbee: the most compressive TVD limiter.
    Superbee,
    /// van Albada's ab(a + b)/(a^2 + b^2) (TVD form): smooth away from extrema.
    VanAlbada,
}

impl Limiter {
    /// Every limiter, in the order of the comparison in docs/.
    pub const ALL: [Limiter; 5] = [
        Limiter::Minmod,
        Limiter::VanLeer,
        Limiter::Mc,
        Limiter::Superbee,
        Limiter::VanAlbada,
    ];

    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Limiter::Minmod => "minmod",
            Limiter::VanLeer => "van-leer",
            Limiter::Mc => "mc",
            Limiter::Superbee => "superbee",
            Limiter::VanAlbada => "van-albada",
        }
    }
}

/// The transport scheme as the command line and TOML name it (`--transport`); with MUSCL the
/// limiter is a separate input (`--limiter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// The paper's first-order upwind scheme.
    #[default]
    Upwind,
    /// Limited second-order reconstruction (MUSCL).
    Muscl,
    /// Fifth-order weighted essentially non-oscillatory reconstruction (WENO5-JS), kept in
    /// [0, 2 phi_upwind]; in the bed a local maximum carries its own value.
    Weno5,
}

impl TransportKind {
    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::Upwind => "upwind",
            TransportKind::Muscl => "muscl",
            TransportKind::Weno5 => "weno5",
        }
    }
}

/// Where the unknowns live (`--grid`): the paper's fixed grid, through which the colloids are
/// carried by a transport scheme, or the material grid, whose faces move with the colloids
/// (docs/model.md, "The material grid").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum GridKind {
    /// N cells of width H/N, fixed in space; the fluxes follow `--transport`.
    #[default]
    Fixed,
    /// N cells of fixed colloid volume whose faces move with the colloid velocity, graded
    /// toward the lid; no transport flux (`--transport` does not apply). IDA or CVODE only.
    Material,
}

impl GridKind {
    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            GridKind::Fixed => "fixed",
            GridKind::Material => "material",
        }
    }
}

/// Where T_d is read on the fixed grid (`--delay-convention`, docs/model.md "Observables"): the
/// first time this value of phi at the lid falls to phi0/2. Both converge at first order in dz
/// to the same continuum value, the material grid's (whose top cell is a layer at the lid).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DelayConvention {
    /// The top cell's average (the paper's reading), for every transport.
    #[default]
    TopCell,
    /// The wall value extrapolated linearly from the two top cells,
    /// phi_top + (phi_top - phi_below)/2 (half the error constant of the top cell's).
    Wall,
}

impl DelayConvention {
    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            DelayConvention::TopCell => "top-cell",
            DelayConvention::Wall => "wall",
        }
    }

    /// Whether this is the default, [`DelayConvention::TopCell`].
    pub fn is_default(&self) -> bool {
        *self == DelayConvention::TopCell
    }
}
