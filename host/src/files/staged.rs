//! Output folders built beside their target and moved into place only when
//! complete: a failed or interrupted run leaves an existing folder byte for
//! byte as it was.
//!
//! The staging folder is a hidden sibling of the target (`.NAME.tmp-PID`),
//! so the final move is a rename within one file system. On Linux an
//! existing target is swapped with the staging folder in one atomic step
//! (`renameat2` with `RENAME_EXCHANGE`); elsewhere, or where the file
//! system refuses the exchange, the old folder is renamed aside first and
//! restored if the second rename fails.
//!
//! A folder is only ever replaced if it is empty or holds nothing but what
//! flocktune writes into a folder of its kind: a folder with other files in
//! it is refused, never deleted.

use std::fmt;
use std::path::{Path, PathBuf};

/// What an output folder holds, for deciding whether an existing one may be replaced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FolderKind {
    /// A run folder (`simulate --out`, `hil --out`).
    Run,
    /// An optimisation folder (`optimize --out`).
    Optimization,
    /// A verification folder (`verify --out`).
    Verification,
}

/// Files a verification folder holds besides `worst/`.
const VERIFICATION_FILES: [&str; 7] = [
    "report.md",
    "trials.csv",
    "verification.json",
    "separation.png",
    "separation.svg",
    "fitness.png",
    "fitness.svg",
];

/// Files a run folder holds (`view.html`: the page `flocktune view` writes there).
const RUN_FILES: [&str; 14] = [
    "summary.json",
    "scenario.json",
    "metrics.csv",
    "trajectories.csv",
    "report.md",
    "hil.json",
    "run.gif",
    "com_error.png",
    "com_error.svg",
    "snapshots.png",
    "snapshots.svg",
    "distances.png",
    "distances.svg",
    "view.html",
];

/// Files an optimisation folder holds besides `runs/`, the gain files and checkpoints.
const OPTIMIZATION_FILES: [&str; 9] = [
    "history.csv",
    "settings.json",
    "table.md",
    "table.csv",
    "report.md",
    "fitness.png",
    "fitness.svg",
    "com_error.png",
    "com_error.svg",
];

impl FolderKind {
    /// Whether `name` (an entry of the folder) is one flocktune writes.
    fn owns(self, name: &str, is_dir: bool) -> bool {
        match self {
            Self::Run => !is_dir && RUN_FILES.contains(&name),
            Self::Verification => {
                if is_dir {
                    name == "worst"
                } else {
                    VERIFICATION_FILES.contains(&name)
                }
            }
            Self::Optimization => {
                if is_dir {
                    return name == "runs";
                }
                let numbered = |prefix: &str, ext: &str| {
                    name.strip_prefix(prefix)
                        .and_then(|r| r.strip_suffix(ext))
                        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
                };
                OPTIMIZATION_FILES.contains(&name)
                    || numbered("gains-", ".blob")
                    || numbered("gains-", ".toml")
                    || numbered("checkpoint-", ".json")
            }
        }
    }
}

/// Why an output folder could not be prepared or moved into place.
#[derive(Debug)]
#[non_exhaustive]
pub enum FolderError {
    /// The target path names no folder (`/`, `..`, an empty path).
    NotAFolderPath(PathBuf),
    /// The target exists and is a file.
    NotAFolder(PathBuf),
    /// The target holds an entry flocktune did not write: it is not replaced.
    Foreign {
        /// The target.
        target: PathBuf,
        /// The entry.
        entry: String,
    },
    /// A file-system operation failed.
    Io {
        /// What was being done.
        what: String,
        /// Why it failed.
        source: std::io::Error,
    },
}

impl fmt::Display for FolderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotAFolderPath(p) => write!(f, "{} does not name an output folder", p.display()),
            Self::NotAFolder(p) => write!(f, "{} exists and is not a folder", p.display()),
            Self::Foreign { target, entry } => write!(
                f,
                "{} holds `{entry}`, which flocktune did not write into such a folder: it is left alone; \
                 choose another output folder or move that file",
                target.display()
            ),
            Self::Io { what, source } => write!(f, "cannot {what}: {source}"),
        }
    }
}

impl std::error::Error for FolderError {}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> FolderError {
    let what = what.into();
    move |source| FolderError::Io { what, source }
}

/// An output folder under construction beside its target.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    kind: FolderKind,
    /// Check again at the commit that the target holds only what flocktune
    /// writes (not for a copy, which carries everything the target held).
    verify: bool,
    done: bool,
}

/// `target`, or the folder a symbolic link at `target` points to (so the
/// link stays a link and its folder is the one written).
fn resolved(target: &Path) -> PathBuf {
    match std::fs::symlink_metadata(target) {
        Ok(meta) if meta.file_type().is_symlink() => {
            std::fs::canonicalize(target).unwrap_or_else(|_| target.to_owned())
        }
        _ => target.to_owned(),
    }
}

/// The name of a hidden sibling of the folder `name`: `.NAME.SUFFIX`, with
/// a long name shortened (and told apart by a hash of it) so the result
/// stays within the 255 bytes file systems allow.
fn sibling_name(name: &str, suffix: &str) -> String {
    if name.len() <= 160 {
        return format!(".{name}.{suffix}");
    }
    let mut cut = 160;
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    // FNV-1a: deterministic across runs, so a resumed run finds its checkpoints.
    let hash =
        name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    format!(".{}-{hash:016x}.{suffix}", &name[..cut])
}

/// The folder holding `target` and `target`'s name.
fn split(target: &Path) -> Result<(PathBuf, String), FolderError> {
    let name = target
        .file_name()
        .filter(|n| !n.is_empty())
        .ok_or_else(|| FolderError::NotAFolderPath(target.to_owned()))?
        .to_string_lossy()
        .into_owned();
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    Ok((parent, name))
}

/// Checks that `target` is absent, or a folder that holds only what
/// flocktune writes into a folder of `kind`.
pub fn check_replaceable(target: &Path, kind: FolderKind) -> Result<(), FolderError> {
    let target = &resolved(target);
    let meta = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(format!("inspect {}", target.display()))(e)),
    };
    if !meta.is_dir() {
        return Err(FolderError::NotAFolder(target.to_owned()));
    }
    let entries = std::fs::read_dir(target).map_err(io(format!("list {}", target.display())))?;
    for entry in entries {
        let entry = entry.map_err(io(format!("list {}", target.display())))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        // A `view.html` of a user's own, not a viewer page, is theirs.
        let foreign_page =
            kind == FolderKind::Run && name == "view.html" && !super::is_view_page(&entry.path());
        if !kind.owns(&name, is_dir) || foreign_page {
            return Err(FolderError::Foreign { target: target.to_owned(), entry: name });
        }
        if kind == FolderKind::Optimization && is_dir {
            check_runs(&entry.path())?;
        }
        if kind == FolderKind::Verification && is_dir {
            check_replaceable(&entry.path(), FolderKind::Run)?;
        }
    }
    Ok(())
}

/// An optimisation's `runs/` holds only run folders `N` and `N-table-i`.
fn check_runs(runs: &Path) -> Result<(), FolderError> {
    let entries = std::fs::read_dir(runs).map_err(io(format!("list {}", runs.display())))?;
    for entry in entries {
        let entry = entry.map_err(io(format!("list {}", runs.display())))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if !is_dir || size_run_name(&name).is_none() {
            return Err(FolderError::Foreign { target: runs.to_owned(), entry: name });
        }
        check_replaceable(&entry.path(), FolderKind::Run)?;
    }
    Ok(())
}

/// The flock size and Table I flag of a run folder's name under `runs/`:
/// `N` or `N-table-i`, N a flock size written without sign or leading zeros.
pub fn size_run_name(name: &str) -> Option<(usize, bool)> {
    let (number, table_i) = match name.strip_suffix("-table-i") {
        Some(n) => (n, true),
        None => (name, false),
    };
    let agents: usize = number.parse().ok()?;
    (agents.to_string() == number).then_some((agents, table_i))
}

impl StagedDir {
    /// A new, empty staging folder for `target`, after checking that
    /// `target` may be replaced; staging folders of this target left by
    /// processes that no longer run are removed.
    pub fn begin(target: &Path, kind: FolderKind) -> Result<Self, FolderError> {
        let target = &resolved(target);
        check_replaceable(target, kind)?;
        let (parent, name) = split(target)?;
        remove_stale(&parent, &name);
        let staging = parent.join(sibling_name(&name, &format!("tmp-{}", std::process::id())));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(io(format!("clear {}", staging.display())))?;
        }
        std::fs::create_dir_all(&staging).map_err(io(format!("create {}", staging.display())))?;
        Ok(Self { target: target.to_owned(), staging, kind, verify: true, done: false })
    }

    /// A hidden sibling of `target` for things that belong to it but not
    /// in it (an optimisation's checkpoints): `.NAME.{suffix}`.
    pub fn sibling(target: &Path, suffix: &str) -> Result<PathBuf, FolderError> {
        let (parent, name) = split(&resolved(target))?;
        Ok(parent.join(sibling_name(&name, suffix)))
    }

    /// A staging folder that starts as a copy of the existing folder
    /// `target` (hard links where the file system allows, so large data
    /// files are not copied; files are replaced, never written in place).
    pub fn copy_of(target: &Path, kind: FolderKind) -> Result<Self, FolderError> {
        let target = &resolved(target);
        let (parent, name) = split(target)?;
        remove_stale(&parent, &name);
        let staging = parent.join(sibling_name(&name, &format!("tmp-{}", std::process::id())));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(io(format!("clear {}", staging.display())))?;
        }
        let staged = Self { target: target.to_owned(), staging, kind, verify: false, done: false };
        link_tree(target, &staged.staging)?;
        Ok(staged)
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder this one will become.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished folder into place, replacing `target`.
    pub fn commit(mut self) -> Result<(), FolderError> {
        let exists = std::fs::symlink_metadata(&self.target).is_ok();
        if !exists {
            std::fs::rename(&self.staging, &self.target)
                .map_err(io(format!("move {} into place", self.target.display())))?;
            self.done = true;
            return Ok(());
        }
        // The target may have changed since the run began.
        if self.verify {
            check_replaceable(&self.target, self.kind)?;
        }
        if exchange(&self.staging, &self.target).is_ok() {
            self.done = true;
            // The staging path now holds the old folder.
            let _ = std::fs::remove_dir_all(&self.staging);
            return Ok(());
        }
        let (parent, name) = split(&self.target)?;
        let old = parent.join(sibling_name(&name, &format!("old-{}", std::process::id())));
        std::fs::rename(&self.target, &old).map_err(io(format!("move {} aside", self.target.display())))?;
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            let _ = std::fs::rename(&old, &self.target);
            return Err(io(format!("move {} into place", self.target.display()))(e));
        }
        self.done = true;
        let _ = std::fs::remove_dir_all(&old);
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Swaps two paths atomically.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        std::ffi::CString::new(p.as_os_str().as_bytes())
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))
    };
    let (a, b) = (c(a)?, c(b)?);
    // SAFETY: both are valid NUL-terminated paths that outlive the call.
    let r = unsafe {
        libc::renameat2(libc::AT_FDCWD, a.as_ptr(), libc::AT_FDCWD, b.as_ptr(), libc::RENAME_EXCHANGE)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Swaps two paths atomically (not available here: the caller falls back).
#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "no atomic exchange"))
}

/// Removes `.NAME.tmp-PID` folders beside `NAME` whose process has ended
/// (Linux, where `/proc` tells).
fn remove_stale(parent: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let marker = sibling_name(name, "tmp-0");
    let prefix = &marker[..marker.len() - 1];
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file.strip_prefix(prefix).and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Recreates the tree `from` at `to`, hard-linking files (copying where
/// links are refused).
fn link_tree(from: &Path, to: &Path) -> Result<(), FolderError> {
    std::fs::create_dir_all(to).map_err(io(format!("create {}", to.display())))?;
    let entries = std::fs::read_dir(from).map_err(io(format!("list {}", from.display())))?;
    for entry in entries {
        let entry = entry.map_err(io(format!("list {}", from.display())))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        let kind = entry.file_type().map_err(io(format!("inspect {}", src.display())))?;
        if kind.is_dir() {
            link_tree(&src, &dst)?;
        } else if std::fs::hard_link(&src, &dst).is_err() {
            std::fs::copy(&src, &dst).map_err(io(format!("copy {}", src.display())))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_committed_folder_replaces_the_old_one_and_a_dropped_one_leaves_it() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("run");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("summary.json"), "old").unwrap();
        let staged = StagedDir::begin(&target, FolderKind::Run).unwrap();
        std::fs::write(staged.path().join("summary.json"), "new").unwrap();
        drop(staged);
        assert_eq!(std::fs::read_to_string(target.join("summary.json")).unwrap(), "old");
        let staged = StagedDir::begin(&target, FolderKind::Run).unwrap();
        std::fs::write(staged.path().join("summary.json"), "new").unwrap();
        staged.commit().unwrap();
        assert_eq!(std::fs::read_to_string(target.join("summary.json")).unwrap(), "new");
        let left: Vec<_> = std::fs::read_dir(root.path()).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(left, ["run"], "no staging folder is left behind");
    }

    #[test]
    fn a_folder_with_foreign_files_is_refused() {
        let root = tempfile::tempdir().unwrap();
        std::fs::write(root.path().join("notes.txt"), "mine").unwrap();
        let err = StagedDir::begin(root.path(), FolderKind::Run).unwrap_err();
        assert!(matches!(&err, FolderError::Foreign { entry, .. } if entry == "notes.txt"), "{err}");
        let file = root.path().join("notes.txt");
        assert!(matches!(StagedDir::begin(&file, FolderKind::Run), Err(FolderError::NotAFolder(_))));
        assert!(FolderKind::Optimization.owns("gains-45.blob", false));
        assert!(!FolderKind::Optimization.owns("gains-.blob", false));
        assert!(!FolderKind::Run.owns("runs", true));
    }

    #[test]
    fn a_copy_starts_with_the_old_contents_and_leaves_them_untouched() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("opt");
        std::fs::create_dir_all(target.join("runs/45")).unwrap();
        std::fs::write(target.join("runs/45/metrics.csv"), "data").unwrap();
        let staged = StagedDir::copy_of(&target, FolderKind::Optimization).unwrap();
        assert_eq!(std::fs::read_to_string(staged.path().join("runs/45/metrics.csv")).unwrap(), "data");
        crate::files::write_atomic(&staged.path().join("runs/45/metrics.csv"), b"redrawn").unwrap();
        assert_eq!(std::fs::read_to_string(target.join("runs/45/metrics.csv")).unwrap(), "data");
        staged.commit().unwrap();
        assert_eq!(std::fs::read_to_string(target.join("runs/45/metrics.csv")).unwrap(), "redrawn");
    }
}
