//! Checkpoints of long runs: the solver state, the trajectory so far, the inputs, the
//! program version and a checksum, written atomically; read back only if every check passes.
//!
//! Layout (little-endian):
//! ```text
//! "GELCKPT\n"  format u32  header_len u64  header (TOML, UTF-8)
//! scalars [f64; 4]: t, last step, max mass error so far, delay time (NaN: not yet)
//! phi [N]  v [N+1]  d(phi)/dt [N]  (material grid: faces [N+1])  interface (t, h) [2 M]
//! snapshots K x (t, phi [N], v [N+1]  (material grid: faces [N+1], phi [N], h))
//! checksum u64: FNV-1a 64 of every byte before it
//! ```
//! On the material grid (`grid = "material"` in the header's configuration) the state is the
//! faces z_0..z_N of the material cells; phi is their average on the run's uniform grid, v and
//! d(phi)/dt are those of the material faces and cells, and every snapshot keeps its material
//! cells, so that a resumed run writes the same material_cells.csv.
//! Why this form: the arrays are raw f64 bits, so a resumed run starts from exactly the state
//! the interrupted one reached (a text round trip of floats is not guaranteed exact); the header
//! is TOML because its float parsing is exact and it writes inf (an empty run's min step).
//! FNV-1a detects truncation and accidental corruption (not tampering: it is no cryptographic
//! hash). v and d(phi)/dt are stored, and checked on reading against the
//! velocity solve of the stored phi: a checkpoint of a different model is refused.
//!
//! IDA's internal history (order, step, difference table) cannot be saved through its public
//! API, so a resumed IDA run restarts at order 1 from phi by IDACalcIC; the explicit
//! solver's state is phi alone, but its step rule's memory (the held stability bound and the
//! Krylov estimate, `discretisation::stability`) is not saved and is evaluated afresh at the
//! resumed state, so the steps after it differ slightly (tests/checkpoint.rs: 1e-10 in h). Writing a periodic checkpoint does not
//! restart anything: the run goes on with its integrator untouched, except under
//! `--solver auto`, which stops and continues at each checkpoint.

use crate::discretisation::material::{MaterialColumn, DEFAULT_GRADING};
use crate::discretisation::{check_state, Column, StateError};
use crate::integrators::SolverStats;
pub use crate::io::summary::fnv1a;
use crate::observables::{MaterialCells, Snapshot, Trajectory};
use crate::physics::{GridKind, Model};
use crate::simulation::{RunConfig, RunRecord, RunState, Start};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"GELCKPT\n";
/// The layout version.
pub const FORMAT: u32 = 1;
/// Most bytes of a checkpoint file read back (a device such as /dev/zero is refused anyway).
pub const MAX_BYTES: u64 = 64 << 30;
/// Most bytes of a checkpoint whose header does not parse that are streamed through the
/// checksum to tell damage from a header this program cannot read.
const UNPARSED_CHECK_CAP: u64 = 1 << 30;
/// The default file name inside a run's output folder.
pub const FILE_NAME: &str = "checkpoint.gck";

/// Why a checkpoint is refused.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// It cannot be read.
    #[error("cannot read checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Anything wrong with its content.
    #[error("refusing checkpoint {path}: {why}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

/// The TOML header.
#[derive(Debug, Serialize, Deserialize)]
struct Header {
    program: String,
    version: String,
    out: PathBuf,
    cells: usize,
    interface_len: usize,
    snapshots: usize,
    phi_min: f64,
    phi_max: f64,
    config: RunConfig,
    stats: SolverStats,
}

/// A saved run state.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// Program version that wrote it.
    pub version: String,
    /// The run's inputs.
    pub config: RunConfig,
    /// The run's output folder.
    pub out: PathBuf,
    /// Time reached \[t_s\].
    pub t: f64,
    /// Last step size \[t_s\].
    pub last_step: f64,
    /// Cell volume fractions at `t`.
    pub phi: Vec<f64>,
    /// Face velocities at `t` (N+1) \[v_s\].
    pub v: Vec<f64>,
    /// d(phi)/dt at `t` [1/t_s] (of the material cells on the material grid).
    pub phi_dot: Vec<f64>,
    /// On the material grid, the faces z_0..z_N of its cells at `t` \[H\].
    pub faces: Option<Vec<f64>>,
    /// Everything recorded up to `t`.
    pub trajectory: Trajectory,
    /// Statistics up to `t`.
    pub stats: SolverStats,
}

impl Checkpoint {
    /// The checkpoint of a stopped run that writes into `out`. Fails only if the state cannot
    /// be evaluated (it always can for a state the run accepted).
    pub fn from_record(record: &RunRecord, out: &Path) -> Result<Self, String> {
        let state = RunState {
            config: &record.config,
            model: record.model,
            t: record.trajectory.t_last(),
            phi: &record.final_phi,
            faces: record.final_faces.as_deref(),
            trajectory: &record.trajectory,
            stats: record.stats.clone(),
        };
        Self::from_state(&state, out)
    }

    /// The checkpoint of a run's state, written while it goes on
    /// ([`crate::simulation::Monitor::checkpoint`]) or after it stopped.
    pub fn from_state(state: &RunState<'_>, out: &Path) -> Result<Self, String> {
        let RunState {
            config,
            model,
            t,
            phi,
            faces,
            trajectory,
            ref stats,
        } = *state;
        let params = &config.params;
        let phi = phi.to_vec();
        let cannot = |e: StateError| format!("the state at t = {t} cannot be saved: {e}");
        let (v, phi_dot, faces) = if params.grid == GridKind::Material {
            let faces = faces
                .filter(|f| f.len() == params.cells + 1)
                .ok_or("the material grid's faces are missing from the state to save")?;
            let (v, phi_dot) = material_rates(model, faces).map_err(cannot)?;
            (v, phi_dot, Some(faces.to_vec()))
        } else {
            let mut column = Column::with_transport(model, params.cells, params.transport_scheme());
            // IDA's accepted states may hold round-off negatives (admitted by its callbacks).
            column.tolerate_negative = true;
            let mut phi_dot = vec![0.0; phi.len()];
            column.rate(&phi, &mut phi_dot).map_err(cannot)?;
            (column.last_velocity().to_vec(), phi_dot, None)
        };
        Ok(Self {
            version: crate::io::summary::version().to_string(),
            config: config.clone(),
            out: std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf()),
            t,
            last_step: stats.last_step,
            v,
            phi,
            phi_dot,
            faces,
            trajectory: trajectory.clone(),
            stats: stats.clone(),
        })
    }

    /// Where a resumed run starts.
    pub fn into_start(self) -> Start {
        Start {
            t: self.t,
            phi: self.phi,
            faces: self.faces,
            trajectory: self.trajectory,
            stats: self.stats,
        }
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let tr = &self.trajectory;
        let header = Header {
            program: "gelcollapse".into(),
            version: self.version.clone(),
            out: self.out.clone(),
            cells: self.phi.len(),
            interface_len: tr.interface.len(),
            snapshots: tr.snapshots.len(),
            phi_min: tr.phi_range.0,
            phi_max: tr.phi_range.1,
            config: self.config.clone(),
            stats: self.stats.clone(),
        };
        let text = toml::to_string(&header).expect("the header serialises");
        let n = self.phi.len();
        let material = self.faces.is_some();
        let (extra, per_snapshot) = layout(n, material);
        let floats =
            4 + 3 * n + 1 + extra + 2 * tr.interface.len() + tr.snapshots.len() * per_snapshot;
        let mut b = Vec::with_capacity(28 + text.len() + 8 * floats + 8);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&FORMAT.to_le_bytes());
        b.extend_from_slice(&(text.len() as u64).to_le_bytes());
        b.extend_from_slice(text.as_bytes());
        let mut put = |x: f64| b.extend_from_slice(&x.to_le_bytes());
        put(self.t);
        put(self.last_step);
        put(tr.max_mass_error);
        put(tr.delay_time.unwrap_or(f64::NAN));
        self.phi
            .iter()
            .chain(&self.v)
            .chain(&self.phi_dot)
            .chain(self.faces.iter().flatten())
            .for_each(|&x| put(x));
        for &(t, h) in &tr.interface {
            put(t);
            put(h);
        }
        for s in &tr.snapshots {
            put(s.t);
            s.phi.iter().chain(&s.v).for_each(|&x| put(x));
            if material {
                let cells = s.material.as_ref().filter(|m| m.faces.len() == n + 1);
                let (faces, phi, h) = match cells {
                    Some(m) => (m.faces.clone(), m.phi.clone(), m.h),
                    // Not produced by the material integrator; kept as NaN, refused on reading.
                    None => (vec![f64::NAN; n + 1], vec![f64::NAN; n], f64::NAN),
                };
                faces.iter().chain(&phi).for_each(|&x| put(x));
                put(h);
            }
        }
        let sum = fnv1a(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    /// Writes the file atomically (a crash leaves the previous checkpoint intact).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::io::atomic::write_atomic(path, &self.to_bytes())
    }

    /// Reads and checks a checkpoint file. Its header is read and checked first: the layout
    /// version from the first 12 bytes, then the file's size against the one the header's own
    /// cell count and counts announce (`announced_len`), so that no more is read into memory
    /// than a checkpoint of that run holds (a 2 GB file starting with the magic bytes took
    /// 2 GB before its version was looked at).
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        use std::io::Read;
        let io = |source| CheckpointError::Io {
            path: path.to_path_buf(),
            source,
        };
        let invalid = |why| CheckpointError::Invalid {
            path: path.to_path_buf(),
            why,
        };
        let mut file = crate::io::read::open_regular(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len > MAX_BYTES {
            return Err(invalid(format!(
                "{len} bytes, more than the {MAX_BYTES} bytes accepted"
            )));
        }
        let mut prefix = Vec::with_capacity(20);
        (&mut file).take(20).read_to_end(&mut prefix).map_err(io)?;
        let hlen = check_prefix(&prefix, len).map_err(invalid)?;
        // The header: at most what the file holds after the prefix and before the checksum.
        if hlen > len.saturating_sub(28) {
            return Err(invalid(
                "corrupt: the checksum does not match its content".into(),
            ));
        }
        let mut text = Vec::with_capacity(hlen as usize);
        (&mut file).take(hlen).read_to_end(&mut text).map_err(io)?;
        match parse_header(&text).map(|h| announced_len(&h, 20 + hlen)) {
            Some(Some(e)) if e == len => {}
            Some(Some(e)) => {
                return Err(invalid(format!(
                    "truncated or extended: {len} bytes where its header announces {e}"
                )))
            }
            Some(None) => {
                return Err(invalid(format!(
                    "its header announces more data than any file holds ({len} bytes here)"
                )))
            }
            None if len > UNPARSED_CHECK_CAP => {
                return Err(invalid(format!(
                    "corrupt: its header does not parse ({len} bytes, too many for a checkpoint \
                     without a header to be checked further)"
                )))
            }
            // An unreadable header: damage (the checksum says so) or a header of another
            // layout, told apart by the checksum over the file, streamed.
            None => {
                let mut sum = crate::io::summary::Fnv1a::new();
                sum.update(&prefix);
                sum.update(&text);
                let mut rest = len - 20 - hlen - 8;
                let mut buf = vec![0u8; 1 << 16];
                while rest > 0 {
                    let k = rest.min(buf.len() as u64) as usize;
                    file.read_exact(&mut buf[..k]).map_err(io)?;
                    sum.update(&buf[..k]);
                    rest -= k as u64;
                }
                let mut stored = [0u8; 8];
                file.read_exact(&mut stored).map_err(io)?;
                return Err(invalid(if u64::from_le_bytes(stored) != sum.finish() {
                    "corrupt: the checksum does not match its content".into()
                } else {
                    "corrupt header (checksum matches, header does not parse)".into()
                }));
            }
        }
        let mut bytes = Vec::with_capacity(len as usize);
        bytes.extend_from_slice(&prefix);
        bytes.extend_from_slice(&text);
        file.take(len - 20 - hlen)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        Self::from_bytes(&bytes).map_err(invalid)
    }

    /// Parses and checks the bytes of a checkpoint; the error says what is wrong.
    pub fn from_bytes(b: &[u8]) -> Result<Self, String> {
        let len = b.len();
        let hlen = check_prefix(&b[..len.min(20)], len as u64)?;
        let body = 20usize.saturating_add(usize::try_from(hlen).unwrap_or(usize::MAX));
        let header: Option<Header> = b.get(20..body).and_then(parse_header);
        // Every length is bounded by the file's size with checked arithmetic (a
        // snapshot count near 2^60 with its checksum recomputed overflowed the capacity).
        let expected = header
            .as_ref()
            .map(|h| announced_len(h, body as u64).and_then(|e| usize::try_from(e).ok()));
        match expected {
            Some(Some(e)) if e == len => {}
            Some(Some(e)) => {
                return Err(format!(
                    "truncated or extended: {len} bytes where its header announces {e}"
                ))
            }
            Some(None) => {
                return Err(format!(
                    "its header announces more data than any file holds ({len} bytes here)"
                ))
            }
            None => {}
        }
        let sum = u64::from_le_bytes(b[len - 8..].try_into().expect("8 bytes"));
        if len < body + 8 || fnv1a(&b[..len - 8]) != sum {
            return Err("corrupt: the checksum does not match its content".into());
        }
        let h = header.ok_or("corrupt header (checksum matches, header does not parse)")?;
        let ours = crate::io::summary::version();
        if h.program != "gelcollapse" || h.version != ours {
            return Err(format!(
                "written by {} {}, this is gelcollapse {ours}: a changed program may solve a \
                 different model, so the run is not continued",
                h.program, h.version
            ));
        }
        h.config
            .validate()
            .map_err(|e| format!("its inputs are invalid: {e}"))?;
        let n = h.cells;
        if n != h.config.params.cells {
            return Err(format!(
                "state of {n} cells for a configuration of {} cells",
                h.config.params.cells
            ));
        }
        let mut pos = body;
        let mut take = |k: usize| -> Vec<f64> {
            let v = b[pos..pos + 8 * k]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            pos += 8 * k;
            v
        };
        let s = take(4);
        let (t, last_step, max_mass_error, delay) = (s[0], s[1], s[2], s[3]);
        let phi = take(n);
        let v = take(n + 1);
        let phi_dot = take(n);
        let material = h.config.params.grid == GridKind::Material;
        let faces = material.then(|| take(n + 1));
        let interface: Vec<(f64, f64)> = take(2 * h.interface_len)
            .chunks_exact(2)
            .map(|p| (p[0], p[1]))
            .collect();
        let snapshots: Vec<Snapshot> = (0..h.snapshots)
            .map(|_| {
                let t = take(1)[0];
                let (phi, v) = (take(n), take(n + 1));
                let material = material.then(|| MaterialCells {
                    faces: take(n + 1),
                    phi: take(n),
                    h: take(1)[0],
                });
                Snapshot {
                    material,
                    t,
                    phi,
                    v,
                }
            })
            .collect();
        let model = Model::new(&h.config.params);
        check_fields(
            &h,
            model.phi_m,
            [t, last_step, max_mass_error, delay],
            &interface,
            &snapshots,
        )?;
        check_state(&phi, model.phi_m, true)
            .map_err(|e| format!("its state is not admissible: {e}"))?;
        let floor = -NEGATIVE_ATOLS * h.config.solver.atol;
        if let Some((k, p)) = phi.iter().enumerate().find(|(_, p)| **p < floor) {
            return Err(format!(
                "its state is not admissible: phi = {} in cell {k} is below {} ({NEGATIVE_ATOLS} \
                 atol below 0, more than the solvers' round-off)",
                crate::physics::scales::compact(*p),
                crate::physics::scales::compact(floor)
            ));
        }
        // The stored velocities must be those of the stored state under this program's model.
        let mut column = Column::with_transport(model, n, h.config.params.transport_scheme());
        column.tolerate_negative = true;
        let evaluated = |e: StateError| format!("its state cannot be evaluated: {e}");
        let (velocity, rate) = match &faces {
            Some(f) => {
                check_material(model, f, &phi, column.grid, &snapshots)?;
                material_rates(model, f).map_err(evaluated)?
            }
            None => {
                let mut rate = vec![0.0; n];
                column.rate(&phi, &mut rate).map_err(evaluated)?;
                (column.last_velocity().to_vec(), rate)
            }
        };
        let close = |a: &[f64], b: &[f64]| {
            let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
            a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * scale)
        };
        if !close(&v, &velocity) || !close(&phi_dot, &rate) {
            return Err(
                "its velocities do not solve the velocity problem of its phi: it does not \
                 belong to this model"
                    .into(),
            );
        }
        let mut trajectory = Trajectory::new(column.grid, model.phi0);
        trajectory.interface = interface;
        trajectory.snapshots = snapshots;
        trajectory.delay_time = (!delay.is_nan()).then_some(delay);
        trajectory.max_mass_error = max_mass_error;
        trajectory.phi_range = (h.phi_min, h.phi_max);
        Ok(Self {
            version: h.version,
            config: h.config,
            out: h.out,
            t,
            last_step,
            phi,
            v,
            phi_dot,
            faces,
            trajectory,
            stats: h.stats,
        })
    }
}

/// How far below 0 a stored phi may lie, in units of the run's atol: the round-off the
/// error-controlled solvers leave (docs/guide/choices.md, "Solvers": CVODE keeps
/// phi >= -8 atol), with a wide margin.
const NEGATIVE_ATOLS: f64 = 1e3;

/// Checks every field read back besides the state (which [`check_state`] and the velocity
/// solve check): the time in [0, t_end), the other scalars finite and in range, the interface
/// trace's times in order up to the time and its heights in [0, 1] H, the snapshots' times in
/// order and their phi in [-1e3 atol, phi_m), the phi range and the statistics' times. A
/// checkpoint whose checksum was recomputed after an edit may hold anything; none of it may
/// reach the outputs.
fn check_fields(
    h: &Header,
    phi_m: f64,
    [t, last_step, max_mass_error, delay]: [f64; 4],
    interface: &[(f64, f64)],
    snapshots: &[Snapshot],
) -> Result<(), String> {
    let compact = crate::physics::scales::compact;
    let t_end = h.config.t_end;
    if !(t.is_finite() && t >= 0.0 && t < t_end) {
        return Err(format!(
            "time {} t_s is not in [0, t_end = {})",
            compact(t),
            compact(t_end)
        ));
    }
    if !(last_step.is_finite() && last_step >= 0.0) {
        return Err(format!(
            "its last step {} t_s is not finite and >= 0",
            compact(last_step)
        ));
    }
    if !(max_mass_error.is_finite() && max_mass_error >= 0.0) {
        return Err(format!(
            "its largest mass error {} is not finite and >= 0",
            compact(max_mass_error)
        ));
    }
    if !(delay.is_nan() || (0.0..=t).contains(&delay)) {
        return Err(format!(
            "its delay time {} t_s is not in [0, t = {}]",
            compact(delay),
            compact(t)
        ));
    }
    let mut previous = 0.0;
    for (i, &(ti, hi)) in interface.iter().enumerate() {
        if !(ti >= previous && ti <= t) {
            return Err(format!(
                "interface point {i}: t = {} t_s is not in [{}, {}] (times in order up to its \
                 time)",
                compact(ti),
                compact(previous),
                compact(t)
            ));
        }
        if !(0.0..=1.0).contains(&hi) {
            return Err(format!(
                "interface point {i}: h = {} H is not in [0, 1]",
                compact(hi)
            ));
        }
        previous = ti;
    }
    if interface.last().map(|p| p.0) != Some(t) {
        return Err("its interface trace does not end at its time".into());
    }
    let floor = -NEGATIVE_ATOLS * h.config.solver.atol;
    let mut previous = 0.0;
    for (i, s) in snapshots.iter().enumerate() {
        if !(s.t >= previous && s.t <= t) {
            return Err(format!(
                "snapshot {i}: t = {} t_s is not in [{}, {}] (times in order up to its time)",
                compact(s.t),
                compact(previous),
                compact(t)
            ));
        }
        if let Some((k, p)) = (s.phi.iter().enumerate()).find(|(_, p)| !(floor..phi_m).contains(*p))
        {
            return Err(format!(
                "snapshot {i} (t = {}): phi = {} in cell {k} is not in [{}, phi_m = {phi_m})",
                compact(s.t),
                compact(*p),
                compact(floor)
            ));
        }
        if s.v.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "snapshot {i} (t = {}): a velocity is not finite",
                compact(s.t)
            ));
        }
        previous = s.t;
    }
    let (lo, hi) = (h.phi_min, h.phi_max);
    if !((floor..phi_m).contains(&lo) && (floor..phi_m).contains(&hi) && lo <= hi) {
        return Err(format!(
            "its phi range [{}, {}] is not inside [{}, phi_m = {phi_m})",
            compact(lo),
            compact(hi),
            compact(floor)
        ));
    }
    let st = &h.stats;
    if !(st.wall_s.is_finite() && st.wall_s >= 0.0) {
        return Err(format!(
            "its wall time {} s is not finite and >= 0",
            compact(st.wall_s)
        ));
    }
    if let Some(r) = st.resumed_at.iter().find(|r| !(0.0..=t).contains(*r)) {
        return Err(format!(
            "its restart time {} t_s is not in [0, t = {}]",
            compact(*r),
            compact(t)
        ));
    }
    Ok(())
}

/// Checks a checkpoint's first bytes (the file is `len` bytes): the magic bytes and the layout
/// version; returns the header's length.
fn check_prefix(prefix: &[u8], len: u64) -> Result<u64, String> {
    if prefix.len() < 20 || &prefix[..8] != MAGIC {
        return Err(if prefix.len() >= 8 && &prefix[..8] == MAGIC {
            format!("truncated ({len} bytes, not even a header)")
        } else {
            "not a gelcollapse checkpoint (wrong magic bytes)".into()
        });
    }
    let format = u32::from_le_bytes(prefix[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(format!(
            "layout version {format}, this program reads version {FORMAT}"
        ));
    }
    Ok(u64::from_le_bytes(
        prefix[12..20].try_into().expect("8 bytes"),
    ))
}

/// The header from its bytes, if they parse.
fn parse_header(text: &[u8]) -> Option<Header> {
    std::str::from_utf8(text)
        .ok()
        .and_then(|h| toml::from_str(h).ok())
}

/// The size in bytes of a checkpoint with header `h` whose arrays begin at byte `body`, from
/// the header's own cell count and counts (checked arithmetic: None if no file could hold it).
fn announced_len(h: &Header, body: u64) -> Option<u64> {
    let n = u64::try_from(h.cells).ok()?;
    let material = h.config.params.grid == GridKind::Material;
    let extra = if material { n.checked_add(1)? } else { 0 };
    let per_snapshot = n
        .checked_mul(if material { 4 } else { 2 })?
        .checked_add(if material { 4 } else { 2 })?;
    let floats = n
        .checked_mul(3)?
        .checked_add(5)?
        .checked_add(extra)?
        .checked_add(u64::try_from(h.interface_len).ok()?.checked_mul(2)?)?
        .checked_add(u64::try_from(h.snapshots).ok()?.checked_mul(per_snapshot)?)?;
    body.checked_add(floats.checked_mul(8)?)?.checked_add(8)
}

/// The floats a checkpoint of `n` cells adds for the material grid: after the state, and per
/// snapshot (the module doc's layout).
fn layout(n: usize, material: bool) -> (usize, usize) {
    if material {
        (n + 1, 4 * n + 4)
    } else {
        (0, 2 * n + 2)
    }
}

/// The velocities of the material faces `faces` (z_0..z_N) [v_s] and d(phi)/dt of their cells
/// [1/t_s]: phi_k = m_k / w_k, so d(phi_k)/dt = -phi_k (v_(k+1) - v_k) / w_k (docs/model.md,
/// "The material grid").
fn material_rates(model: Model, faces: &[f64]) -> Result<(Vec<f64>, Vec<f64>), StateError> {
    let n = faces.len() - 1;
    let mut column = MaterialColumn::new(model, n, DEFAULT_GRADING);
    let v = column.velocity(&faces[1..n])?.to_vec();
    let (phi, w) = (column.phi(), column.widths());
    let phi_dot = (0..n).map(|k| -phi[k] * (v[k + 1] - v[k]) / w[k]).collect();
    Ok((v, phi_dot))
}

/// A material-grid checkpoint's faces must bound the unit column, hold this model's colloid
/// volume in every cell below maximum packing, and average to its `phi`; its snapshots must
/// carry material cells of finite values.
fn check_material(
    model: Model,
    faces: &[f64],
    phi: &[f64],
    grid: crate::discretisation::Grid,
    snapshots: &[Snapshot],
) -> Result<(), String> {
    let n = phi.len();
    if faces[0] != 0.0 || faces[n] != 1.0 {
        return Err(format!(
            "its material faces run from {} to {}, not from 0 to 1",
            faces[0], faces[n]
        ));
    }
    let mut column = MaterialColumn::new(model, n, DEFAULT_GRADING);
    column
        .set_state(&faces[1..n])
        .map_err(|e| format!("its material cells are not admissible: {e}"))?;
    let mut average = vec![0.0; n];
    column.resample(&grid, &mut average);
    if average.iter().zip(phi).any(|(a, p)| (a - p).abs() > 1e-12) {
        return Err(
            "its phi is not the average of its material cells: it does not belong to this \
             model (phi0 and N fix every cell's colloid volume)"
                .into(),
        );
    }
    let finite =
        |m: &MaterialCells| m.faces.iter().chain(&m.phi).all(|x| x.is_finite()) && m.h.is_finite();
    if snapshots
        .iter()
        .any(|s| !s.material.as_ref().is_some_and(finite))
    {
        return Err("a snapshot's material cells are missing or not finite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::SolverKind;
    use crate::physics::Params;
    use crate::simulation::{run_with, Monitor, SolverSettings};

    /// Stops a run after `n` steps.
    struct After(u64);
    impl Monitor for After {
        fn stop_requested(&mut self) -> bool {
            if self.0 == 0 {
                return true;
            }
            self.0 -= 1;
            false
        }
    }

    fn stopped(kind: SolverKind) -> RunRecord {
        let config = RunConfig {
            params: Params {
                cells: 64,
                ..Params::default()
            },
            t_end: 1.0,
            times: vec![0.0, 0.5, 1.0],
            solver: SolverSettings {
                kind,
                ..SolverSettings::default()
            },
        };
        let r = run_with(&config, None, &mut After(20));
        assert!(r.stopped && r.failure.is_none());
        r
    }

    #[test]
    fn a_checkpoint_round_trips_exactly() {
        let r = stopped(SolverKind::Ida);
        let ck = Checkpoint::from_record(&r, Path::new("/tmp/x")).unwrap();
        let back = Checkpoint::from_bytes(&ck.to_bytes()).unwrap();
        assert_eq!(back.phi, ck.phi);
        assert_eq!(back.v, ck.v);
        assert_eq!(back.phi_dot, ck.phi_dot);
        assert_eq!(back.t, ck.t);
        assert_eq!(back.config, ck.config);
        assert_eq!(back.stats, ck.stats);
        assert_eq!(back.trajectory.interface, ck.trajectory.interface);
        assert_eq!(back.trajectory.snapshots, ck.trajectory.snapshots);
        assert_eq!(back.trajectory.delay_time, ck.trajectory.delay_time);
    }

    #[test]
    fn mismatched_version_or_model_is_refused() {
        let r = stopped(SolverKind::Explicit);
        let ck = Checkpoint::from_record(&r, Path::new("/tmp/x")).unwrap();
        let mut other = ck.clone();
        other.version = "0.0.1".into();
        let e = Checkpoint::from_bytes(&other.to_bytes()).unwrap_err();
        assert!(e.contains("written by gelcollapse 0.0.1"), "{e}");
        let mut other = ck.clone();
        other.config.params.u = 10.0;
        let e = Checkpoint::from_bytes(&other.to_bytes()).unwrap_err();
        assert!(e.contains("does not belong to this model"), "{e}");
        let mut other = ck;
        other.config.params.cells = 32;
        let e = Checkpoint::from_bytes(&other.to_bytes()).unwrap_err();
        assert!(e.contains("state of 64 cells"), "{e}");
    }
}
