//! One writer per output folder, and result sets committed whole.
//!
//! Every command that writes an `--out` folder opens it with [`OutDir::open`] after its input
//! is validated and before any work:
//!
//! 1. **The lock.** `DIR/.stickslip.lock` is opened and locked with `flock(LOCK_EX | LOCK_NB)`;
//!    the holder writes its pid into it. A second run into the same folder is refused at once
//!    ([`Error::OutputBusy`], exit code 2) naming the folder and the holder's pid. The kernel
//!    drops the lock when the holder's descriptor closes, however the process ends (a kill -9
//!    included), so a stale lock cannot exist; the lock file itself is never removed (removing
//!    it would let a second process lock a fresh inode while the first still holds the old).
//! 2. **Recovery.** Under the lock, what a killed run left is settled: a staging folder with
//!    its commit manifest is rolled forward (see 4), one without is removed whole, and
//!    `.NAME.PID.tmp` files of other pids (temporaries of [`super::write::write_atomic`]) are
//!    removed. Only then does the run start.
//! 3. **Staging.** The run writes every file of its set into `DIR/.staging-PID/` (the same file
//!    system as `DIR`, so each rename below is atomic).
//! 4. **Commit.** [`OutDir::commit`] syncs every staged file, writes the set's file list
//!    (`.stickslip-set`) into the staging folder, then the manifest `MANIFEST` (the new set's
//!    files and the old set's files it no longer has) by write-to-temporary, fsync and rename,
//!    and fsyncs the staging folder: the manifest's rename is the commit point. Then each staged
//!    file is renamed over its target, the files the new set lacks are removed, `DIR` is
//!    fsynced and the staging folder is removed.
//!
//! Why this gives the old set or the new set after a kill at any moment (POSIX: `rename(2)`
//! within one file system replaces its target atomically, and `fsync` of a folder makes its
//! renames durable): before the manifest exists nothing in `DIR` outside the staging folder has
//! changed, and recovery deletes the staging folder: the old set. Once the manifest exists every
//! file of the new set is durable in the staging folder or already moved; the roll forward only
//! moves what is still staged and removes what is listed, so it can be repeated after a kill in
//! the middle of it any number of times, and it ends with exactly the new set. The files a kill
//! leaves half-moved are therefore settled by the next run into the folder (any command, under
//! the lock, before its work); the result set is what the folder holds once recovered, which
//! [`recover`] also gives to readers and tests.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::unix::io::AsRawFd;
use std::path::{Component, Path, PathBuf};

/// The lock file inside every output folder (holds the writer's pid).
pub const LOCK_FILE: &str = ".stickslip.lock";
/// The list of the files of the committed set (one name a line).
pub const SET_FILE: &str = ".stickslip-set";
/// The prefix of staging folders: `.staging-PID`.
pub const STAGING_PREFIX: &str = ".staging-";
/// The commit marker inside a staging folder, written last and read first.
pub const MANIFEST: &str = "MANIFEST";

/// What a staging folder commits: its files (relative paths) and the old set's files to remove.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// The files of the new set, relative to the output folder.
    pub files: Vec<String>,
    /// Files of the output folder removed by the commit (the old set's that the new one lacks,
    /// and state the run leaves behind, such as an atlas's partial files).
    pub remove: Vec<String>,
    /// Files already in the output folder renamed into the set (from, to), such as an atlas's
    /// partial files, which live outside the staging folder so that a resume can read them.
    #[serde(default)]
    pub moves: Vec<(String, String)>,
}

/// An output folder held by this process: locked, recovered, with a staging folder.
#[derive(Debug)]
pub struct OutDir {
    dir: PathBuf,
    staging: PathBuf,
    /// Kept open: the flock lives as long as this descriptor.
    _lock: File,
    committed: bool,
    /// The outermost folder this open created (None where `dir` existed): removed again,
    /// with the lock file, when the run ends without committing anything.
    created: Option<PathBuf>,
}

/// `path` with `.` dropped and each `..` cancelling the component before it (lexically), so
/// that `a/../out` names `out` and no stray `a/` is created. A leading `..` stays.
pub fn normalise(path: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir) => {}
                _ => out.push(c),
            },
            c => out.push(c),
        }
    }
    if out.is_empty() {
        return PathBuf::from(".");
    }
    out.iter().collect()
}

fn output_path(path: &Path, reason: impl Into<String>) -> Error {
    Error::OutputPath {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// The OS error without its "(os error N)" tail, for one clear message.
fn os_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

impl OutDir {
    /// Creates (if needed), locks and recovers the folder `dir`, and makes this run's staging
    /// folder. Errs with [`Error::OutputPath`] where `dir` is not a folder or cannot be made or
    /// written, and [`Error::OutputBusy`] where another run holds it (both exit code 2).
    pub fn open(dir: &Path) -> Result<OutDir> {
        let dir = normalise(dir);
        if dir.exists() && !dir.is_dir() {
            return Err(output_path(
                &dir,
                "it exists and is not a folder (give a folder for --out)",
            ));
        }
        let mut created = None;
        let mut up = dir.clone();
        while !up.as_os_str().is_empty() && !up.exists() {
            created = Some(up.clone());
            if !up.pop() {
                break;
            }
        }
        std::fs::create_dir_all(&dir).map_err(|e| {
            output_path(
                &dir,
                format!(
                    "the folder cannot be created: {} (give a writable folder for --out)",
                    os_reason(&e)
                ),
            )
        })?;
        let lock_path = dir.join(LOCK_FILE);
        let mut lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| {
                output_path(
                    &dir,
                    format!(
                        "the folder cannot be written: {} (give a writable folder for --out)",
                        os_reason(&e)
                    ),
                )
            })?;
        // SAFETY: flock on a descriptor this function owns; no memory is shared.
        let rc = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                let mut text = String::new();
                let _ = lock.read_to_string(&mut text);
                return Err(Error::OutputBusy {
                    path: dir.display().to_string(),
                    pid: text.trim().to_string(),
                });
            }
            return Err(output_path(
                &dir,
                format!("the folder cannot be locked: {}", os_reason(&e)),
            ));
        }
        let pid = std::process::id();
        (|| -> std::io::Result<()> {
            lock.set_len(0)?;
            lock.seek(SeekFrom::Start(0))?;
            writeln!(lock, "{pid}")?;
            lock.sync_data()
        })()
        .map_err(|e| Error::io(&lock_path, e))?;
        recover(&dir)?;
        let staging = dir.join(format!("{STAGING_PREFIX}{pid}"));
        std::fs::create_dir(&staging).map_err(|e| Error::io(&staging, e))?;
        Ok(OutDir {
            dir,
            staging,
            _lock: lock,
            committed: false,
            created,
        })
    }

    /// The output folder (normalised).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where this run writes its files.
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Switches the staged files in as the folder's set (see the module doc), removing the old
    /// set's files the new one lacks and the names in `also_remove`. Returns the new set.
    pub fn commit(self, also_remove: &[String]) -> Result<Vec<String>> {
        self.commit_with(&[], also_remove)
    }

    /// [`OutDir::commit`], with `moves` (from, to): files of the output folder itself renamed
    /// into the set in the same commit (each `from` synced by the caller).
    pub fn commit_with(
        mut self,
        moves: &[(String, String)],
        also_remove: &[String],
    ) -> Result<Vec<String>> {
        let mut files = Vec::new();
        list_files(&self.staging, Path::new(""), &mut files)?;
        files.retain(|f| f != MANIFEST && f != SET_FILE);
        files.extend(moves.iter().map(|(_, to)| to.clone()));
        files.sort();
        files.dedup();
        for f in files
            .iter()
            .filter(|f| !moves.iter().any(|(_, to)| to == *f))
        {
            let p = self.staging.join(f);
            File::open(&p)
                .and_then(|h| h.sync_all())
                .map_err(|e| Error::io(&p, e))?;
        }
        let old = read_set(&self.dir);
        let mut remove: Vec<String> = old
            .into_iter()
            .chain(also_remove.iter().cloned())
            .filter(|r| !files.contains(r))
            .collect();
        remove.sort();
        remove.dedup();
        let mut set_text = files.join("\n");
        set_text.push('\n');
        super::write::write_atomic(&self.staging.join(SET_FILE), set_text.as_bytes())?;
        let mut listed: Vec<String> = files
            .iter()
            .filter(|f| !moves.iter().any(|(_, to)| to == *f))
            .cloned()
            .collect();
        listed.push(SET_FILE.to_string());
        let manifest = Manifest {
            files: listed,
            remove,
            moves: moves.to_vec(),
        };
        super::write::write_json(&self.staging.join(MANIFEST), &manifest)?;
        sync_dir(&self.staging)?;
        // The commit point has passed: from here a kill is rolled forward by the next run.
        roll_forward(&self.dir, &self.staging, &manifest)?;
        self.committed = true;
        Ok(files)
    }
}

impl Drop for OutDir {
    /// A run that ends without committing leaves the old set: its staging folder goes.
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
            // A folder this run made and left without a result set goes again (the lock is
            // still held: a second run that opened the lock file meanwhile was refused).
            if let Some(top) = &self.created {
                let only_lock = std::fs::read_dir(&self.dir)
                    .map(|d| d.filter_map(|e| e.ok()).all(|e| e.file_name() == LOCK_FILE))
                    .unwrap_or(false);
                if only_lock {
                    let _ = std::fs::remove_file(self.dir.join(LOCK_FILE));
                    let mut d = self.dir.clone();
                    while std::fs::remove_dir(&d).is_ok() && &d != top && d.pop() {}
                }
            }
        }
    }
}

/// The files of the committed set of `dir` (empty where none was recorded).
pub fn read_set(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join(SET_FILE))
        .map(|s| {
            s.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect()
        })
        .unwrap_or_default()
}

/// Settles what killed runs left in `dir`: rolls committed staging folders forward, removes
/// uncommitted ones and the temporaries of other pids. Call it only while holding the folder's
/// lock (as [`OutDir::open`] does), or where no writer can be running (a test after a kill).
pub fn recover(dir: &Path) -> Result<()> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(dir, e)),
    };
    let own_tmp = format!(".{}.tmp", std::process::id());
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        if name.starts_with(STAGING_PREFIX) && path.is_dir() {
            let manifest = std::fs::read_to_string(path.join(MANIFEST))
                .ok()
                .and_then(|s| serde_json::from_str::<Manifest>(&s).ok());
            match manifest {
                Some(m) => roll_forward(dir, &path, &m)?,
                None => std::fs::remove_dir_all(&path).map_err(|e| Error::io(&path, e))?,
            }
        } else if is_temporary(&name) && !name.ends_with(&own_tmp) {
            let _ = std::fs::remove_file(&path);
        }
    }
    Ok(())
}

/// `.NAME.PID.tmp`, the temporary of an atomic write.
fn is_temporary(name: &str) -> bool {
    let Some(stem) = name.strip_suffix(".tmp") else {
        return false;
    };
    let Some((_, pid)) = stem.rsplit_once('.') else {
        return false;
    };
    name.starts_with('.') && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
}

/// Moves what is still staged into `dir`, renames the manifest's moves whose source is still
/// there, removes what the manifest lists, syncs `dir` and
/// removes the staging folder. Repeatable: a kill anywhere in it is finished by the next call.
fn roll_forward(dir: &Path, staging: &Path, m: &Manifest) -> Result<()> {
    for f in &m.files {
        let from = staging.join(f);
        if from.exists() {
            let to = dir.join(f);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
            }
            std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
        }
    }
    for (from, to) in &m.moves {
        let from = dir.join(from);
        if from.exists() {
            let to = dir.join(to);
            std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
        }
    }
    for r in &m.remove {
        let p = dir.join(r);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&p, e)),
        }
    }
    sync_dir(dir)?;
    std::fs::remove_dir_all(staging).map_err(|e| Error::io(staging, e))?;
    Ok(())
}

/// Makes the renames and removals inside `dir` durable.
fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| Error::io(dir, e))
}

/// The files under `root/rel`, as paths relative to `root`.
fn list_files(root: &Path, rel: &Path, out: &mut Vec<String>) -> Result<()> {
    let here = root.join(rel);
    for entry in std::fs::read_dir(&here).map_err(|e| Error::io(&here, e))? {
        let entry = entry.map_err(|e| Error::io(&here, e))?;
        let name = rel.join(entry.file_name());
        let ty = entry.file_type().map_err(|e| Error::io(entry.path(), e))?;
        if ty.is_dir() {
            list_files(root, &name, out)?;
        } else {
            out.push(name.to_string_lossy().into_owned());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parent_components_cancel_lexically() {
        assert_eq!(normalise(Path::new("a/../out")), PathBuf::from("out"));
        assert_eq!(normalise(Path::new("./x/./y/..")), PathBuf::from("x"));
        assert_eq!(normalise(Path::new("../x")), PathBuf::from("../x"));
        assert_eq!(normalise(Path::new("/../x")), PathBuf::from("/x"));
        assert_eq!(normalise(Path::new("a/..")), PathBuf::from("."));
    }

    #[test]
    fn temporaries_are_recognised_by_name() {
        assert!(is_temporary(".sweep.csv.1234.tmp"));
        assert!(!is_temporary("sweep.csv"));
        assert!(!is_temporary(".sweep.csv.tmp"));
        assert!(!is_temporary(".atlas.csv.partial"));
    }

    #[test]
    fn a_second_open_is_refused_naming_the_holder() {
        let t = tempfile::tempdir().unwrap();
        let first = OutDir::open(t.path()).unwrap();
        // flock locks belong to the open file description: a second open in this process
        // conflicts as one from another process would.
        match OutDir::open(t.path()) {
            Err(Error::OutputBusy { pid, .. }) => assert_eq!(pid, std::process::id().to_string()),
            other => panic!("expected OutputBusy, got {other:?}"),
        }
        drop(first);
        OutDir::open(t.path()).unwrap();
    }

    #[test]
    fn commit_replaces_the_old_set_and_recovery_settles_a_half_done_commit() {
        let t = tempfile::tempdir().unwrap();
        let d = OutDir::open(t.path()).unwrap();
        std::fs::write(d.staging().join("a.csv"), "old a").unwrap();
        std::fs::write(d.staging().join("b.png"), "old b").unwrap();
        d.commit(&[]).unwrap();
        assert_eq!(read_set(t.path()), vec!["a.csv", "b.png"]);
        // A new set without b.png: b.png goes.
        let d = OutDir::open(t.path()).unwrap();
        std::fs::write(d.staging().join("a.csv"), "new a").unwrap();
        d.commit(&[]).unwrap();
        assert_eq!(
            std::fs::read_to_string(t.path().join("a.csv")).unwrap(),
            "new a"
        );
        assert!(!t.path().join("b.png").exists());
        // A staging folder with a manifest, half moved (as after a kill): rolled forward.
        let s = t.path().join(".staging-999999");
        std::fs::create_dir(&s).unwrap();
        std::fs::write(s.join("c.csv"), "c").unwrap();
        std::fs::write(t.path().join("d.csv"), "d, moved before the kill").unwrap();
        let m = Manifest {
            files: vec!["c.csv".into(), "d.csv".into()],
            remove: vec!["a.csv".into()],
            moves: vec![],
        };
        std::fs::write(s.join(MANIFEST), serde_json::to_string(&m).unwrap()).unwrap();
        // An uncommitted staging folder and a stale temporary: removed.
        let u = t.path().join(".staging-999998");
        std::fs::create_dir(&u).unwrap();
        std::fs::write(u.join("a.csv"), "torn").unwrap();
        std::fs::write(t.path().join(".a.csv.999998.tmp"), "torn").unwrap();
        recover(t.path()).unwrap();
        assert!(!s.exists() && !u.exists());
        assert!(!t.path().join(".a.csv.999998.tmp").exists());
        assert!(!t.path().join("a.csv").exists());
        assert_eq!(
            std::fs::read_to_string(t.path().join("c.csv")).unwrap(),
            "c"
        );
    }

    #[test]
    fn a_run_that_fails_leaves_the_old_set() {
        let t = tempfile::tempdir().unwrap();
        let d = OutDir::open(t.path()).unwrap();
        std::fs::write(d.staging().join("a.csv"), "old").unwrap();
        d.commit(&[]).unwrap();
        {
            let d = OutDir::open(t.path()).unwrap();
            std::fs::write(d.staging().join("a.csv"), "new, never committed").unwrap();
        }
        assert_eq!(
            std::fs::read_to_string(t.path().join("a.csv")).unwrap(),
            "old"
        );
        let left: Vec<_> = std::fs::read_dir(t.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(STAGING_PREFIX))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn a_folder_made_by_a_run_that_fails_goes_again() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("a/b/out");
        drop(OutDir::open(&d).unwrap());
        assert!(!t.path().join("a").exists());
        // One that existed stays.
        drop(OutDir::open(t.path()).unwrap());
        assert!(t.path().exists());
    }

    #[test]
    fn a_file_in_place_of_the_folder_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let f = t.path().join("file");
        std::fs::write(&f, "x").unwrap();
        assert!(matches!(OutDir::open(&f), Err(Error::OutputPath { .. })));
    }
}
