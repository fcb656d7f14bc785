//! `optimize` and `verify` spread over the processes of an MPI job give
//! the outputs of one process, byte for byte, for any number of processes;
//! a process that dies ends the job and leaves a checkpoint that resumes
//! with another number of processes.
//!
//! Built with `--features mpi`; needs Open MPI's `mpirun` (`bash .ci/run`
//! installs it). The processes are oversubscribed on this machine's cores.

#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_flocktune");

/// `mpirun -n ranks flocktune args`, or the plain program for `ranks` 0.
fn command(ranks: usize, args: &[&str]) -> Command {
    if ranks == 0 {
        let mut c = Command::new(BIN);
        c.args(args);
        return c;
    }
    let mut c = Command::new("mpirun");
    c.args(["--allow-run-as-root", "--oversubscribe", "-n", &ranks.to_string(), BIN]).args(args);
    // Containers forbid the cross-process memory copies of the shared-memory transport.
    c.env("OMPI_MCA_btl_vader_single_copy_mechanism", "none");
    c
}

fn run(ranks: usize, args: &[&str]) -> Output {
    let out = command(ranks, args).output().expect("mpirun runs");
    assert!(
        out.status.success(),
        "{ranks} processes: {args:?}\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every file under `dir`, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((path.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&path).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn assert_same_folders(a: &Path, b: &Path, what: &str) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{what}: the same files");
    for ((path, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(x == y, "{what}: {} differs", path.display());
    }
}

const OPTIMIZE: [&str; 10] =
    ["optimize", "--paper", "--agents", "20", "--generations", "3", "--steps", "150", "--layouts", "2"];

#[test]
fn optimize_on_one_two_and_three_processes_writes_the_folder_of_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let single = out("single");
    run(0, &[&OPTIMIZE[..], &["--out", &single]].concat());
    for ranks in [1, 2, 3] {
        let folder = out(&format!("ranks-{ranks}"));
        let printed = run(ranks, &[&OPTIMIZE[..], &["--out", &folder]].concat());
        assert_same_folders(Path::new(&single), Path::new(&folder), &format!("{ranks} processes"));
        // One process speaks for the job.
        let stdout = String::from_utf8_lossy(&printed.stdout);
        assert_eq!(stdout.matches("wrote ").count(), 1, "{stdout}");
    }
}

#[test]
fn verify_on_one_two_and_three_processes_prints_the_json_of_one() {
    let args = ["verify", "--agents", "20", "--trials", "7", "--steps", "120", "--json"];
    let single = run(0, &args).stdout;
    assert!(!single.is_empty());
    for ranks in [1, 2, 3] {
        assert_eq!(run(ranks, &args).stdout, single, "{ranks} processes");
    }
}

/// The pid of the process of rank `rank` among `mpirun`'s children running BIN.
fn rank_pid(rank: usize) -> Option<u32> {
    let wanted = format!("OMPI_COMM_WORLD_RANK={rank}");
    for entry in std::fs::read_dir("/proc").ok()? {
        let path = entry.ok()?.path();
        let Some(pid) = path.file_name().and_then(|n| n.to_str()).and_then(|n| n.parse::<u32>().ok()) else {
            continue;
        };
        let exe = std::fs::read_link(path.join("exe")).ok();
        let env = std::fs::read(path.join("environ")).unwrap_or_default();
        let ours = exe.is_some_and(|e| e == Path::new(BIN));
        if ours && env.split(|b| *b == 0).any(|v| v == wanted.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

fn wait_for(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        assert!(start.elapsed() < limit, "the job did not end");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_killed_process_ends_the_job_and_the_run_resumes_on_another_count() {
    let dir = tempfile::tempdir().unwrap();
    let (reference, folder) = (dir.path().join("reference"), dir.path().join("killed"));
    let long = ["optimize", "--paper", "--agents", "20", "--generations", "12", "--steps", "200"];
    run(0, &[&long[..], &["--out", reference.to_str().unwrap()]].concat());
    let mut child = command(2, &[&long[..], &["--out", folder.to_str().unwrap()]].concat())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Kill process 1 once a generation has been checkpointed.
    let checkpoint = dir.path().join(".killed.checkpoints").join("checkpoint-20.ftck");
    let start = Instant::now();
    while !checkpoint.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the job ended before its first checkpoint");
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = rank_pid(1).expect("process 1 of the job");
    assert!(Command::new("kill").args(["-KILL", &pid.to_string()]).status().unwrap().success());
    let status = wait_for(&mut child, Duration::from_secs(60));
    assert!(!status.success(), "the job must fail when a process dies");
    let mut said = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut said).unwrap();
    assert!(said.contains("rank 1") && said.contains("--resume"), "{said}");
    assert!(!folder.exists(), "no output folder from a failed job");
    assert!(checkpoint.exists(), "the checkpoint is left in place");
    // Resumed on three processes, then compared with the uninterrupted run.
    run(3, &[&long[..], &["--out", folder.to_str().unwrap(), "--resume"]].concat());
    assert_same_folders(&reference, &folder, "resumed on 3 processes");
    assert!(!checkpoint.exists(), "a finished run removes its checkpoint");
}
