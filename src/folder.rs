//! The output folder of a run: an exclusive lock for the run's lifetime, the run's
//! identity (a hash of every resolved input) in a manifest written first and in summary.json
//! written last, and the checks that keep a run from taking a folder or a file that is not its
//! own.
//!
//! State of a folder: summary.json whose `run.id` is the manifest's run id: complete (or, by its
//! `results.status`, failed or interrupted); anything else: incomplete. A run's outputs are
//! written aside and swapped in once all are complete ([`crate::io::Staging`]), so the previous
//! run's files stay as they were until then; a killed overwrite of another run reads as
//! incomplete (the manifest names the new run, the summary the old one).

use crate::checkpoint::{Checkpoint, FILE_NAME, MAGIC};
use crate::io::atomic::clean_temporaries;
use crate::io::read::{read_text_capped, JSON_CAP};
use crate::io::summary::run_id;
use crate::simulation::RunConfig;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::{FileExt, MetadataExt};
use std::path::{Path, PathBuf};

/// A folder or file a run may not take: bad input (the program exits with code 2), with a
/// message that says why and what to do.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FolderError(pub String);

/// The lock file of a folder (kept: removing it would race with a run that just opened it).
pub const LOCK_NAME: &str = ".gelcollapse.lock";
/// The manifest: program, run id and inputs of the run that owns the folder, written first.
pub const MANIFEST_NAME: &str = ".gelcollapse-run.json";
/// Every file a run writes into its folder (a run replaces or removes these, and only these).
pub const RUN_FILES: &[&str] = &[
    "summary.json",
    "interface.csv",
    "profiles.csv",
    "velocity.csv",
    "material_cells.csv",
    "interface.png",
    "interface.svg",
    "profiles.png",
    "profiles.svg",
    FILE_NAME,
    MANIFEST_NAME,
];

/// The lock note (`pid N (command)`), read from offset 0 whatever the file position.
fn lock_note(file: &File) -> String {
    let mut buf = [0u8; 4096];
    let n = file.read_at(&mut buf, 0).unwrap_or(0);
    String::from_utf8_lossy(&buf[..n]).trim().to_string()
}

/// An exclusive lock on an output folder, released when dropped (or when the process dies,
/// so a lock left by a killed run is never stale).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

/// Creates `dir` if needed and takes its lock; a folder another process holds is refused
/// (exit 2) naming the holder, and so is a filesystem root or the home folder
/// ([`refuse_shared_folder`]).
pub fn lock(dir: &Path, what: &str) -> Result<FolderLock, FolderError> {
    refuse_shared_folder(dir)?;
    fs::create_dir_all(dir).map_err(|e| {
        FolderError(format!(
            "output folder {} is not writable (it cannot be created: {e})",
            dir.display()
        ))
    })?;
    let path = dir.join(LOCK_NAME);
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| {
            FolderError(format!(
                "output folder {} is not writable: {e}",
                dir.display()
            ))
        })?;
    match crate::os::try_lock_exclusive(&file) {
        crate::os::Lock::Taken => {}
        crate::os::Lock::HeldElsewhere => {
            // The holder writes its pid just after taking the lock: wait briefly for it, so
            // the message names the holder rather than "starting up".
            let mut holder = lock_note(&file);
            for _ in 0..50 {
                if holder.ends_with(')') {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
                holder = lock_note(&file);
            }
            let holder = holder.as_str();
            return Err(FolderError(format!(
                "output folder {} is in use by another gelcollapse ({}); wait for it to \
                 finish or choose another --out",
                dir.display(),
                if holder.is_empty() {
                    "starting up"
                } else {
                    holder
                }
            )));
        }
        crate::os::Lock::Unsupported(e) => crate::warn_line!(
            "warning: cannot lock output folder {} ({e}): two runs into it at once would not \
             be detected",
            dir.display()
        ),
    }
    // Written in place, then cut to length: the file is never empty once a run held it.
    let note = format!("pid {} ({what})\n", std::process::id());
    file.write_all_at(note.as_bytes(), 0)
        .and_then(|_| file.set_len(note.len() as u64))
        .map_err(|e| {
            FolderError(format!(
                "output folder {} is not writable: {e}",
                dir.display()
            ))
        })?;
    Ok(FolderLock { _file: file })
}

/// Refuses (exit 2) a filesystem root or the home folder as an output folder: a command's
/// files, and `--force`'s removals, belong in a folder of their own.
pub fn refuse_shared_folder(dir: &Path) -> Result<(), FolderError> {
    let real = |p: &Path| {
        let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        fs::canonicalize(&abs).unwrap_or(abs)
    };
    let here = real(dir);
    let home = std::env::var_os("HOME")
        .filter(|h| !h.is_empty())
        .map(|h| real(Path::new(&h)));
    let why = if here.parent().is_none() {
        "a filesystem root"
    } else if home.as_deref() == Some(here.as_path()) {
        "the home folder"
    } else {
        return Ok(());
    };
    Err(FolderError(format!(
        "refusing output folder {}: it is {why}; choose a folder of its own (e.g. {})",
        dir.display(),
        here.join("results").display()
    )))
}

/// Takes the lock of a checkpoint file kept outside its run's folder (`--checkpoint`), the
/// file `.NAME.lock` beside it, for the run's lifetime as [`lock`] does for a folder: two runs
/// (into any folders) never write or remove one checkpoint. A checkpoint in use by another
/// process is refused (exit 2) naming the holder. The default checkpoint, inside the run's
/// folder, is covered by the folder's lock: None is returned for it.
pub fn lock_checkpoint(
    checkpoint: &Path,
    out: &Path,
    what: &str,
) -> Result<Option<FolderLock>, FolderError> {
    if same_file(checkpoint, &out.join(FILE_NAME)) {
        return Ok(None);
    }
    let name = checkpoint
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let path = checkpoint.with_file_name(format!(".{name}.lock"));
    let refuse = |why: String| {
        FolderError(format!(
            "refusing --checkpoint {}: {why}",
            checkpoint.display()
        ))
    };
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| refuse(format!("its lock {} cannot be opened: {e}", path.display())))?;
    match crate::os::try_lock_exclusive(&file) {
        crate::os::Lock::Taken => {}
        crate::os::Lock::HeldElsewhere => {
            let holder = lock_note(&file);
            return Err(refuse(format!(
                "another gelcollapse uses it ({}); wait for it to finish or choose another \
                 --checkpoint",
                if holder.is_empty() {
                    "starting up"
                } else {
                    &holder
                }
            )));
        }
        crate::os::Lock::Unsupported(e) => crate::warn_line!(
            "warning: cannot lock checkpoint {} ({e}): two runs sharing it would not be detected",
            checkpoint.display()
        ),
    }
    let note = format!("pid {} ({what})\n", std::process::id());
    let _ = file
        .write_all_at(note.as_bytes(), 0)
        .and_then(|_| file.set_len(note.len() as u64));
    Ok(Some(FolderLock { _file: file }))
}

/// Who holds a folder's files.
#[derive(Debug, PartialEq)]
pub enum Holder {
    /// Nothing of a run.
    Empty,
    /// A run with this id (and a description for messages).
    Run {
        /// Its run id.
        id: String,
        /// What is there.
        what: String,
    },
    /// Files a run writes, of no identifiable run, or another command's outputs.
    Unknown(String),
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    let text = read_text_capped(path, JSON_CAP).ok()?;
    serde_json::from_str(&text).ok()
}

/// Whether `path` is a regular file starting with the checkpoint magic bytes.
pub fn is_checkpoint_file(path: &Path) -> bool {
    let Ok(mut f) = crate::io::read::open_regular(path) else {
        return false;
    };
    let mut head = [0u8; 8];
    f.read_exact(&mut head).is_ok() && &head == MAGIC
}

/// The run id the manifest in `dir` names, if there is one.
pub fn manifest_run_id(dir: &Path) -> Option<String> {
    let m = read_json(&dir.join(MANIFEST_NAME))?;
    m.get("run_id")?.as_str().map(str::to_string)
}

/// The status of the finished run (completed or failed) whose summary.json `dir` holds, of
/// whatever inputs; None if there is none or it was interrupted.
pub fn finished_run(dir: &Path) -> Option<String> {
    let summary = read_json(&dir.join("summary.json"))?;
    let status = summary.pointer("/results/status")?.as_str()?;
    (status != "interrupted").then(|| status.to_string())
}

/// "a completed run", "an interrupted run".
fn article(status: &str) -> String {
    let an = status.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {status} run", if an { "an" } else { "a" })
}

/// The run whose files `dir` holds.
pub fn holder(dir: &Path) -> Holder {
    let summary = read_json(&dir.join("summary.json"));
    let status = summary
        .as_ref()
        .and_then(|s| s.pointer("/results/status")?.as_str().map(str::to_string));
    if let Some(m) = read_json(&dir.join(MANIFEST_NAME)) {
        if let Some(id) = m.get("run_id").and_then(|v| v.as_str()) {
            let same_summary = summary
                .as_ref()
                .and_then(|s| s.pointer("/run/id")?.as_str().map(|x| x == id))
                .unwrap_or(false);
            let what = match (&status, same_summary) {
                (Some(st), true) => article(st),
                _ if dir.join(FILE_NAME).exists() => {
                    "an interrupted run with its checkpoint".into()
                }
                _ => "an incomplete run".into(),
            };
            return Holder::Run {
                id: id.to_string(),
                what,
            };
        }
    }
    if let Some(s) = &summary {
        return match s.pointer("/run/id").and_then(|v| v.as_str()) {
            Some(id) => Holder::Run {
                id: id.to_string(),
                what: article(status.as_deref().unwrap_or("finished")),
            },
            None => Holder::Unknown("a summary.json of an earlier gelcollapse version".into()),
        };
    }
    let ck = dir.join(FILE_NAME);
    if ck.exists() {
        return match Checkpoint::read(&ck) {
            Ok(c) => Holder::Run {
                id: run_id(&c.config),
                what: format!("an interrupted run (checkpoint at t = {} t_s)", c.t),
            },
            Err(_) => Holder::Unknown(format!("{FILE_NAME} of an unidentified run")),
        };
    }
    if let Some(c) = commands_present(dir, None).first() {
        return Holder::Unknown(c.clone());
    }
    let present: Vec<&str> = RUN_FILES
        .iter()
        .copied()
        .chain(["sweep.json", "sweep.csv", "validation.json"])
        .filter(|n| dir.join(n).exists())
        .collect();
    if present.is_empty() {
        Holder::Empty
    } else {
        Holder::Unknown(format!(
            "files of an unidentified run ({})",
            present.join(", ")
        ))
    }
}

/// Claims the (locked) folder `dir` for the run `config`: refuses a folder holding another run
/// unless `force` (which removes that run's checkpoint; its other files stay until the new
/// run's outputs replace them), then removes stale temporaries and writes the manifest. The
/// outputs of a finished run already there are left in place.
///
/// `input_files` (the configuration file) are refused (exit 2), with or without `force`, if
/// one is a file the run writes or removes in `dir`.
pub fn claim(
    dir: &Path,
    config: &RunConfig,
    force: bool,
    command: &str,
    input_files: &[&Path],
) -> Result<(), FolderError> {
    let names: Vec<&str> = RUN_FILES.iter().copied().chain([LOCK_NAME]).collect();
    refuse_inputs_among(dir, &names, input_files, "run")?;
    let id = run_id(config);
    match holder(dir) {
        Holder::Empty => {}
        Holder::Run { id: other, .. } if other == id => {}
        _ if force => {
            let ck = dir.join(FILE_NAME);
            if is_checkpoint_file(&ck) {
                let _ = fs::remove_file(&ck);
            }
        }
        Holder::Run { what, .. } => {
            return Err(FolderError(format!(
                "output folder {} holds {what} with other inputs; {command}",
                dir.display()
            )))
        }
        Holder::Unknown(what) => {
            return Err(FolderError(format!(
                "output folder {} holds {what}; {command}",
                dir.display()
            )))
        }
    }
    let fail = |e: io::Error| {
        FolderError(format!(
            "output folder {} is not writable: {e}",
            dir.display()
        ))
    };
    clean_temporaries(dir);
    let manifest = serde_json::json!({
        "program": "gelcollapse",
        "version": crate::io::summary::version(),
        "run_id": id,
        "config": config,
    });
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| fail(io::Error::other(e)))?;
    crate::io::atomic::write_atomic(&dir.join(MANIFEST_NAME), text.as_bytes()).map_err(fail)
}

/// The commands other than `run` that claim their output folder ([`claim_command`]), with the
/// files each writes under fixed names (figures' names depend on its cases; its manifest lists
/// them).
pub const COMMANDS: &[(&str, &[&str])] = &[
    ("velocity", &["velocity_t0.csv", "velocity_t0.png"]),
    (
        "validate",
        &[
            "validation.csv",
            "validation.png",
            "validation.json",
            "validation_windows.png",
        ],
    ),
    (
        "converge",
        &["converge.csv", "converge.png", "converge.json"],
    ),
    ("figures", &[]),
    ("fit", &["fit.json", "fit.csv", "fit.png", "fit.svg"]),
    (
        "reference",
        &[
            "reference.json",
            "reference.csv",
            "reference.png",
            "reference.svg",
        ],
    ),
    (
        "sensitivity",
        &[
            "sensitivity.csv",
            "sensitivity.json",
            "sensitivity.png",
            "sensitivity.svg",
        ],
    ),
    (
        "compare",
        &["compare.json", "compare.csv", "compare.png", "compare.svg"],
    ),
];

/// The manifest of `command`'s outputs in a folder: its identity and the files it wrote.
pub fn command_manifest_name(command: &str) -> String {
    format!(".gelcollapse-{command}.json")
}

/// The identity of a command's outputs: a hash of the command and every resolved input
/// (`inputs` in its Debug form, which prints every float exactly).
pub fn command_id(command: &str, inputs: &impl std::fmt::Debug) -> String {
    let text = format!("{command}\n{inputs:?}");
    format!("{:016x}", crate::checkpoint::fnv1a(text.as_bytes()))
}

/// (id, files) of `command`'s manifest in `dir`; None if there is none, Some((None, _)) if it
/// cannot be read.
fn command_manifest(dir: &Path, command: &str) -> Option<(Option<String>, Vec<String>)> {
    let path = dir.join(command_manifest_name(command));
    if fs::symlink_metadata(&path).is_err() {
        return None;
    }
    let m = read_json(&path);
    let id = m
        .as_ref()
        .and_then(|m| m.get("id")?.as_str().map(str::to_string));
    let files = m
        .as_ref()
        .and_then(|m| m.get("files")?.as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|f| f.as_str().map(str::to_string))
        .collect();
    Some((id, files))
}

/// What the folder holds of the commands other than `except`: "the outputs of `gelcollapse
/// velocity`", one entry per command.
fn commands_present(dir: &Path, except: Option<&str>) -> Vec<String> {
    COMMANDS
        .iter()
        .filter(|(c, _)| Some(*c) != except)
        .filter(|(c, files)| {
            command_manifest(dir, c).is_some() || files.iter().any(|f| dir.join(f).exists())
        })
        .map(|(c, _)| format!("the outputs of `gelcollapse {c}`"))
        .collect()
}

/// A file name a manifest may list: a plain name inside the folder (no path, not hidden).
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && !name.contains('/')
        && Path::new(name).file_name().is_some_and(|n| n == name)
}

/// A folder claimed by one of [`COMMANDS`] ([`claim_command`]); [`Self::finish`] records the
/// files written.
#[derive(Debug)]
pub struct CommandClaim {
    dir: PathBuf,
    command: String,
    id: String,
    inputs: String,
}

impl CommandClaim {
    /// Records the files the command wrote in its manifest (replacing the list written at the
    /// claim).
    pub fn finish(&self, written: &[PathBuf]) -> Result<(), FolderError> {
        let files: Vec<String> = written
            .iter()
            .filter(|p| p.parent() == Some(self.dir.as_path()))
            .filter_map(|p| p.file_name()?.to_str().map(str::to_string))
            .collect();
        write_command_manifest(&self.dir, &self.command, &self.id, &self.inputs, &files)
    }
}

fn write_command_manifest(
    dir: &Path,
    command: &str,
    id: &str,
    inputs: &str,
    files: &[String],
) -> Result<(), FolderError> {
    let manifest = serde_json::json!({
        "program": "gelcollapse",
        "version": crate::io::summary::version(),
        "command": command,
        "id": id,
        "inputs": inputs,
        "files": files,
    });
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    crate::io::atomic::write_atomic(&dir.join(command_manifest_name(command)), text.as_bytes())
        .map_err(|e| {
            FolderError(format!(
                "output folder {} is not writable: {e}",
                dir.display()
            ))
        })
}

/// Claims the (locked) folder `dir` for `command` (one of [`COMMANDS`]) with resolved
/// `inputs`, as [`claim`] does for a run: a folder holding a run, another command's
/// outputs, or this command's outputs of other inputs is refused (exit 2, naming it) unless
/// `force`; a rerun with identical inputs is fine. `force` removes only this command's old
/// files (those its manifest lists and its fixed names), never another run's or command's.
///
/// `input_files` are the files the command reads (data, solution, profiles, configuration): one
/// that is a file the command writes or removes in `dir` is refused (exit 2), with or without
/// `force`.
pub fn claim_command(
    dir: &Path,
    command: &str,
    inputs: &impl std::fmt::Debug,
    force: bool,
    input_files: &[&Path],
) -> Result<CommandClaim, FolderError> {
    let id = command_id(command, inputs);
    let inputs = format!("{inputs:?}");
    let fixed: &[&str] = COMMANDS
        .iter()
        .find(|(c, _)| *c == command)
        .map_or(&[], |(_, f)| f);
    let own = command_manifest(dir, command);
    let manifest_name = command_manifest_name(command);
    let listed: Vec<String> = own.as_ref().map(|o| o.1.clone()).unwrap_or_default();
    let touched: Vec<&str> = fixed
        .iter()
        .copied()
        .chain(listed.iter().map(String::as_str).filter(|n| plain_name(n)))
        .chain([manifest_name.as_str(), LOCK_NAME])
        .collect();
    refuse_inputs_among(dir, &touched, input_files, command)?;
    let hint = "choose another --out, or pass --force to write there (only this command's old \
                files are removed)";
    let refuse = |what: String| {
        Err(FolderError(format!(
            "output folder {} holds {what}; {hint}",
            dir.display()
        )))
    };
    let mut others = Vec::new();
    match holder(dir) {
        Holder::Empty => {}
        Holder::Run { what, .. } => others.push(what),
        // holder() names a command's outputs as Unknown: listed below, per command.
        Holder::Unknown(what) if !what.starts_with("the outputs of `gelcollapse") => {
            others.push(what)
        }
        Holder::Unknown(_) => {}
    }
    others.extend(commands_present(dir, Some(command)));
    let mut old_files: Vec<String> = Vec::new();
    let same = match &own {
        Some((Some(other), files)) => {
            old_files = files.clone();
            *other == id
        }
        Some((None, _)) => false,
        None => !fixed.iter().any(|f| dir.join(f).exists()),
    };
    if !force {
        if let Some(what) = others.first() {
            return refuse(what.clone());
        }
        if !same {
            return refuse(match own {
                Some((Some(_), _)) => format!("`gelcollapse {command}` outputs of other inputs"),
                Some((None, _)) => format!(
                    "an unreadable {} of `gelcollapse {command}`",
                    command_manifest_name(command)
                ),
                None => format!("`gelcollapse {command}` outputs of unidentified inputs"),
            });
        }
    }
    if !same {
        for name in old_files
            .iter()
            .map(String::as_str)
            .chain(fixed.iter().copied())
            .filter(|n| plain_name(n))
        {
            let p = dir.join(name);
            if fs::symlink_metadata(&p).is_ok_and(|m| m.is_file()) {
                let _ = fs::remove_file(&p);
            }
        }
        old_files.clear();
    }
    clean_temporaries(dir);
    // Written first: a command killed while writing leaves its identity, so that only a rerun
    // with the same inputs (or --force) takes the folder.
    let files: Vec<String> = old_files
        .into_iter()
        .chain(fixed.iter().map(|f| f.to_string()))
        .collect();
    write_command_manifest(dir, command, &id, &inputs, &files)?;
    Ok(CommandClaim {
        dir: dir.to_path_buf(),
        command: command.to_string(),
        id,
        inputs,
    })
}

/// Refuses (exit 2) an input file of `command` that is one of the files `names` it writes or
/// removes in `dir`, or a temporary file there (removed once the process that wrote it is
/// gone).
fn refuse_inputs_among(
    dir: &Path,
    names: &[&str],
    input_files: &[&Path],
    command: &str,
) -> Result<(), FolderError> {
    for input in input_files {
        let hit = names.iter().find(|n| same_file(input, &dir.join(n)));
        let folder = fs::canonicalize(dir).unwrap_or_else(|_| resolved(dir));
        let temporary = (resolved(input).parent() == Some(folder.as_path()))
            .then(|| input.file_name()?.to_str())
            .flatten()
            .filter(|n| crate::io::atomic::temporary_pid(n).is_some());
        if let Some(name) = hit.copied().or(temporary) {
            return Err(FolderError(format!(
                "refusing to write into {}: the input file {} is its {name}, a file `gelcollapse \
                 {command}` writes or removes there; an input is never overwritten, not even \
                 with --force (copy it elsewhere, or choose another --out)",
                dir.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// `path` made absolute with its folder's symbolic links resolved (the file itself need not
/// exist).
fn resolved(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    match (abs.parent(), abs.file_name()) {
        (Some(parent), Some(name)) => fs::canonicalize(parent)
            .map(|p| p.join(name))
            .unwrap_or(abs.clone()),
        _ => abs,
    }
}

/// Whether two paths name the same file (same resolved path, or the same inode).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if resolved(a) == resolved(b) {
        return true;
    }
    match (fs::metadata(a), fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Checks the checkpoint path of a run into `out` before it starts: its folder must
/// exist; it must not be the configuration file or a file the run writes; an existing file
/// there must be a checkpoint of this run (or, with `force`, of any run).
pub fn check_checkpoint_path(
    ck: &Path,
    out: &Path,
    config_file: Option<&Path>,
    config: &RunConfig,
    force: bool,
) -> Result<(), FolderError> {
    let refuse = |why: String| {
        Err(FolderError(format!(
            "refusing --checkpoint {}: {why}",
            ck.display()
        )))
    };
    let parent = match ck.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // The output folder itself is created by the run; any other must exist up front (
    // a missing folder was found only at the first checkpoint, hours in).
    if !parent.is_dir() && resolved(&parent) != resolved(out) {
        return refuse(format!("its folder {} does not exist", parent.display()));
    }
    if ck.file_name().is_none() || ck.is_dir() {
        return refuse("it is a folder, not a file".into());
    }
    if let Some(c) = config_file {
        if same_file(ck, c) {
            return refuse("it is the configuration file".into());
        }
    }
    for name in RUN_FILES.iter().chain(&[LOCK_NAME]) {
        if *name != FILE_NAME && same_file(ck, &out.join(name)) {
            return refuse(format!("it is {name}, an output of this run"));
        }
    }
    if fs::symlink_metadata(ck).is_err() {
        return Ok(());
    }
    if !fs::metadata(ck).is_ok_and(|m| m.is_file()) {
        return refuse("it exists and is not a regular file".into());
    }
    if !is_checkpoint_file(ck) {
        return refuse(
            "the file exists and is not a gelcollapse checkpoint; it is left alone (choose \
             another path)"
                .into(),
        );
    }
    if force {
        return Ok(());
    }
    match Checkpoint::read(ck) {
        Ok(c) if run_id(&c.config) == run_id(config) => refuse(format!(
            "it holds this run's own checkpoint (at t = {} t_s): continue it with `gelcollapse \
             resume {}`, or pass --force to start over",
            c.t,
            ck.display()
        )),
        // Another run's checkpoint in the output folder: the folder's business ([`claim`]).
        _ if same_file(ck, &out.join(FILE_NAME)) => Ok(()),
        Ok(c) => refuse(format!(
            "it holds the checkpoint of another run (at t = {} t_s, into {}); continue that \
             one with `gelcollapse resume`, or pass --force to overwrite it",
            c.t,
            c.out.display()
        )),
        Err(e) => refuse(format!("{e}; pass --force to overwrite it")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::atomic::temporary_pid;

    #[test]
    fn temporaries_are_recognised_by_their_pattern_only() {
        assert_eq!(temporary_pid(".summary.json.123.tmp"), Some(123));
        assert_eq!(temporary_pid(".interface.png.77-3.tmp.png"), Some(77));
        assert_eq!(temporary_pid("summary.json.123.tmp"), None);
        assert_eq!(temporary_pid(".notes.tmp"), None);
        assert_eq!(temporary_pid(".a.12.tmpx"), None);
    }

    #[test]
    fn a_filesystem_root_is_refused_as_an_output_folder_however_spelled() {
        for root in ["/", "/tmp/..", "//"] {
            let e = refuse_shared_folder(Path::new(root))
                .unwrap_err()
                .to_string();
            assert!(e.contains("it is a filesystem root"), "{root}: {e}");
        }
        refuse_shared_folder(Path::new("/tmp/results")).unwrap();
    }

    #[test]
    fn a_second_lock_is_refused_naming_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let _a = lock(dir.path(), "run").unwrap();
        // flock locks belong to the open file description: a second open is refused.
        let e = lock(dir.path(), "run").unwrap_err().to_string();
        assert!(e.contains("in use by another gelcollapse"), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        drop(_a);
        lock(dir.path(), "run").unwrap();
    }
}
